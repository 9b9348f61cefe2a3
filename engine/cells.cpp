#include "engine/cells.hpp"

#include "engine/config.hpp"

namespace colony {

namespace {
template <class T>
void permute(std::vector<T>& v, const std::vector<std::uint32_t>& perm, std::vector<T>& scratch) {
  scratch.resize(perm.size());
  const std::uint32_t* __restrict at = perm.data();
  const T* __restrict from = v.data();
  T* __restrict to = scratch.data();
  for (std::size_t k = 0; k < perm.size(); ++k) to[k] = from[at[k]];
  v.swap(scratch);
}
}  // namespace

void Cells::reorder(const std::vector<std::uint32_t>& perm, ReorderScratch& s) {
  std::vector<double>* const arrays[] = {&x, &y, &ux, &uy, &length, &mass, &div_length, &check_x, &check_y,
                                         &check_ux, &check_uy, &frozen_overlap};
  constexpr int kArrays = sizeof arrays / sizeof arrays[0];
  // Two halves of the arrays, one per thread (copies: the result is the same either way).
#pragma omp parallel for schedule(static) if (perm.size() >= 65536)
  for (int h = 0; h < 2; ++h) {
    for (int k = h * kArrays / 2; k < (h + 1) * kArrays / 2; ++k) permute(*arrays[k], perm, s.d[h]);
    if (h == 0) {
      permute(frozen, perm, s.u8);
      permute(lineage, perm, s.i64b);
    } else {
      permute(id, perm, s.i64);
    }
  }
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
    case IntegratorKind::Rkc1: return "rkc1";
    case IntegratorKind::Ros2: return "ros2";
  }
  return "?";
}

}  // namespace colony
