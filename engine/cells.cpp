#include "engine/cells.hpp"

#include "engine/config.hpp"

namespace colony {

namespace {
template <class T>
void permute(std::vector<T>& v, const std::vector<std::uint32_t>& perm) {
  std::vector<T> out(perm.size());
  for (std::size_t k = 0; k < perm.size(); ++k) out[k] = v[perm[k]];
  v.swap(out);
}
}  // namespace

void Cells::reorder(const std::vector<std::uint32_t>& perm) {
  permute(x, perm); permute(y, perm); permute(ux, perm); permute(uy, perm);
  permute(length, perm); permute(mass, perm); permute(div_length, perm);
  permute(frozen, perm); permute(id, perm);
  permute(check_x, perm); permute(check_y, perm); permute(check_ux, perm); permute(check_uy, perm);
  permute(frozen_overlap, perm);
}

const char* scene_name(SceneKind s) {
  switch (s) {
    case SceneKind::Strip2D: return "strip2d";
    case SceneKind::Radial2D: return "radial2d";
    case SceneKind::Vertical2D: return "vertical2d";
    case SceneKind::Agents1D: return "agents1d";
    case SceneKind::Continuum1DIncompressible: return "continuum1d-incompressible";
    case SceneKind::Continuum1DCompressible: return "continuum1d-compressible";
  }
  return "?";
}

const char* integrator_name(IntegratorKind k) {
  switch (k) {
    case IntegratorKind::ExplicitEuler: return "explicit_euler";
    case IntegratorKind::AdaptiveEuler: return "adaptive_euler";
    case IntegratorKind::ImplicitEuler: return "implicit_euler";
    case IntegratorKind::Rkc2: return "rkc2";
    case IntegratorKind::Ros2: return "ros2";
  }
  return "?";
}

}  // namespace colony
