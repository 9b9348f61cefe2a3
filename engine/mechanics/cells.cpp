#include "engine/mechanics/cells.hpp"

#include "engine/core/config.hpp"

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

void Cells::save(StateWriter& w) const {
  w.put("cells.x", x); w.put("cells.y", y); w.put("cells.ux", ux); w.put("cells.uy", uy);
  w.put("cells.length", length); w.put("cells.mass", mass); w.put("cells.div_length", div_length);
  w.put("cells.frozen", frozen); w.put("cells.id", id); w.put("cells.lineage", lineage);
  w.put("cells.check_x", check_x); w.put("cells.check_y", check_y); w.put("cells.check_ux", check_ux);
  w.put("cells.check_uy", check_uy); w.put("cells.frozen_overlap", frozen_overlap);
}

void Cells::load(StateReader& r) {
  r.get("cells.x", x); r.get("cells.y", y); r.get("cells.ux", ux); r.get("cells.uy", uy);
  r.get("cells.length", length); r.get("cells.mass", mass); r.get("cells.div_length", div_length);
  r.get("cells.frozen", frozen); r.get("cells.id", id); r.get("cells.lineage", lineage);
  r.get("cells.check_x", check_x); r.get("cells.check_y", check_y); r.get("cells.check_ux", check_ux);
  r.get("cells.check_uy", check_uy); r.get("cells.frozen_overlap", frozen_overlap);
  const std::size_t n = x.size();
  for (std::size_t s : {y.size(), ux.size(), uy.size(), length.size(), mass.size(), div_length.size(), frozen.size(),
                        id.size(), lineage.size(), check_x.size(), check_y.size(), check_ux.size(), check_uy.size(),
                        frozen_overlap.size()})
    if (s != n) throw StateError("checkpoint state: the cell arrays differ in length");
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
