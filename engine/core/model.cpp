#include "engine/core/model.hpp"

#include <stdexcept>

#include "engine/agents2d/simulation.hpp"
#include "engine/oned/agents1d.hpp"
#include "engine/oned/continuum1d.hpp"

namespace colony {

const char* status_name(RunStatus s) {
  switch (s) {
    case RunStatus::Running: return "running";
    case RunStatus::Successful: return "successful";
    case RunStatus::Unstable: return "unstable";
    case RunStatus::Cancelled: return "cancelled";
    case RunStatus::LimitReached: return "limit_reached";
    case RunStatus::Suspended: return "suspended";
  }
  return "?";
}

std::unique_ptr<Model> make_model(const RunConfig& c) {
  switch (c.scene) {
    case SceneKind::Strip2D:
    case SceneKind::Radial2D:
    case SceneKind::Vertical2D: return std::make_unique<Simulation>(c);
    case SceneKind::Agents1D: return make_agents1d(c);
    case SceneKind::Continuum1DIncompressible: return make_continuum_incompressible(c);
    case SceneKind::Continuum1DCompressible: return make_continuum_compressible(c);
  }
  throw std::invalid_argument("unknown scene");
}

}  // namespace colony
