#include "api/runner.hpp"

#include <omp.h>

namespace colony::api {

RunOutcome run_to_file(const ResolvedSpec& spec, const std::string& output_path,
                       RunObserver* observer, int threads) {
  if (threads > 0) omp_set_num_threads(threads);
  Simulation sim(spec.config);
  ResultWriter writer(output_path);
  return run_simulation(sim, &writer, observer);
}

}  // namespace colony::api
