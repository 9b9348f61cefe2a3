#include "api/runner.hpp"

#include <omp.h>

#include <filesystem>

#include "engine/h5_writer.hpp"
#include "results/xdmf.hpp"

namespace colony::api {

RunOutcome run_to_file(const ResolvedSpec& spec, const std::string& output_path,
                       RunObserver* observer, int threads) {
  if (threads > 0) omp_set_num_threads(threads);
  const std::unique_ptr<Model> model = make_model(spec.config);
  RunOutcome o;
  {
    ResultWriter writer(output_path);
    o = run_simulation(*model, &writer, observer);
  }
  // The XDMF sidecar beside it (OUT.h5 -> OUT.xmf), for ParaView. Not part of the result: if it
  // cannot be written the run still stands (colony xdmf OUT.h5 writes it again).
  std::filesystem::path xmf(output_path);
  xmf.replace_extension(".xmf");
  if (xmf.string() != output_path) {
    try {
      results::write_xdmf(output_path, xmf.string(), std::filesystem::path(output_path).filename().string());
    } catch (const std::exception& e) {
      o.message += " (no XDMF sidecar: " + std::string(e.what()) + ")";
    }
  }
  return o;
}

}  // namespace colony::api
