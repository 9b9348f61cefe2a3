#include "engine/core/parallel.hpp"
#include "engine/mechanics/stiff.hpp"

#include <algorithm>
#include <cmath>

namespace colony {

namespace {
// ContactOperator: a pair gets the stiffness floor when its gap is below the reach plus this
// many times what the start velocities close over the step. The start velocities are explicit
// Euler's; the step's own are smaller wherever K is stiff, so 2 should be ample, but 2 held
// only 3x the explicit blow-up on 1000-cell colonies (a stage overlap reached 1.0 d: pairs
// just outside the floor closing within the step) where 10 held 300-1000x (docs/NUMERICS.md).
constexpr double kAnticipation = 10.0;

// T_j(w0), T_j'(w0), T_j''(w0) for j = 0..s (Chebyshev polynomials of the first kind).
void chebyshev(int s, double w0, std::vector<double>& T, std::vector<double>& dT, std::vector<double>& d2T) {
  T.assign(s + 1, 0); dT.assign(s + 1, 0); d2T.assign(s + 1, 0);
  T[0] = 1;
  T[1] = w0; dT[1] = 1;
  for (int j = 2; j <= s; ++j) {
    T[j] = 2 * w0 * T[j - 1] - T[j - 2];
    dT[j] = 2 * T[j - 1] + 2 * w0 * dT[j - 1] - dT[j - 2];
    d2T[j] = 4 * dT[j - 1] + 2 * w0 * d2T[j - 1] - d2T[j - 2];
  }
}

// Fewest stages (>= 2) whose stability interval covers dt_rho: a first guess from the interval
// per s^2, corrected with the exact bound of `coefficients(s, damping)`.
int fewest_stages(double dt_rho, double damping, double per_s2, RkcCoefficients (*coefficients)(int, double)) {
  int s = std::max(2, static_cast<int>(std::ceil(std::sqrt(dt_rho / per_s2))));
  while (s > 2 && coefficients(s - 1, damping).stability_bound >= dt_rho) --s;
  while (coefficients(s, damping).stability_bound < dt_rho) ++s;
  return s;
}
}  // namespace

RkcCoefficients rkc2_coefficients(int s, double damping) {
  // Sommeijer, Shampine & Verwer (1998), J. Comput. Appl. Math. 88, 315, Eqs. (2.4)-(2.8):
  // damping eps (theirs 2/13), w0 = 1 + eps/s^2, w1 = T_s'(w0)/T_s''(w0), b_j = T_j''/T_j'^2 (j >= 2),
  // b_0 = b_1 = b_2, a_j = 1 - b_j T_j(w0).
  RkcCoefficients c;
  c.stages = s;
  c.damping = damping;
  const double w0 = 1.0 + damping / (static_cast<double>(s) * s);
  std::vector<double> T, dT, d2T;
  chebyshev(s, w0, T, dT, d2T);
  const double w1 = dT[s] / d2T[s];
  std::vector<double> b(s + 1), a(s + 1);
  for (int j = 2; j <= s; ++j) b[j] = d2T[j] / (dT[j] * dT[j]);
  b[0] = b[1] = b[2];
  for (int j = 0; j <= s; ++j) a[j] = 1 - b[j] * T[j];
  c.mu.assign(s + 1, 0); c.nu.assign(s + 1, 0); c.mut.assign(s + 1, 0); c.gt.assign(s + 1, 0);
  c.mut[1] = b[1] * w1;
  for (int j = 2; j <= s; ++j) {
    c.mu[j] = 2 * b[j] * w0 / b[j - 1];
    c.nu[j] = -b[j] / b[j - 2];
    c.mut[j] = 2 * b[j] * w1 / b[j - 1];
    c.gt[j] = -a[j - 1] * c.mut[j];
  }
  // The stability polynomial is a_s + b_s T_s(w0 + w1 z): bounded while w0 + w1 z >= -1.
  c.stability_bound = (1 + w0) / w1;
  return c;
}

int rkc2_stages(double dt_rho, double damping) {
  // beta(s) / s^2 is 0.650 at eps = 2/13, 0.623 at 0.5, 0.589 at 1, 0.535 at 2 (for s = 15);
  // start from a fit to that.
  return fewest_stages(dt_rho, damping, std::max(0.3, 0.667 - 0.055 * damping), rkc2_coefficients);
}

RkcCoefficients rkc1_coefficients(int s, double damping) {
  // The stage j polynomial is T_j(w0 + w1 z) / T_j(w0) (b_j = 1 / T_j(w0)), so
  // Y_1 = w1/w0 dt F_0 and, for j >= 2, mu_j = 2 w0 T_(j-1)/T_j, nu_j = -T_(j-2)/T_j,
  // mut_j = 2 w1 T_(j-1)/T_j (mu_j + nu_j = 1).
  RkcCoefficients c;
  c.stages = s;
  c.order = 1;
  c.damping = damping;
  const double w0 = 1.0 + damping / (static_cast<double>(s) * s);
  std::vector<double> T, dT, d2T;
  chebyshev(s, w0, T, dT, d2T);
  const double w1 = T[s] / dT[s];
  c.mu.assign(s + 1, 0); c.nu.assign(s + 1, 0); c.mut.assign(s + 1, 0); c.gt.assign(s + 1, 0);
  c.mut[1] = w1 / w0;
  for (int j = 2; j <= s; ++j) {
    c.mu[j] = 2 * w0 * T[j - 1] / T[j];
    c.nu[j] = -T[j - 2] / T[j];
    c.mut[j] = 2 * w1 * T[j - 1] / T[j];
  }
  c.stability_bound = (1 + w0) / w1;
  // R(z) = T_s(w0 + w1 z) / T_s(w0): R''(0) = w1^2 T_s''(w0) / T_s(w0); local error
  // (1 - R''(0)) dt^2 y'' / 2.
  c.error_factor = 0.5 * (1.0 - w1 * w1 * d2T[s] / T[s]);
  return c;
}

int rkc1_stages(double dt_rho, double damping) {
  // Start from the large-s interval, 2 tanh(sqrt(2 eps)) / sqrt(2 eps) s^2 (~2 - 4 eps / 3 for
  // small eps).
  const double q = std::sqrt(2.0 * damping);
  return fewest_stages(dt_rho, damping, q > 1e-8 ? 2.0 * std::tanh(q) / q : 2.0, rkc1_coefficients);
}

void ContactOperator::capture(const Cells& cells, const NeighbourList& list,
                              const HertzContacts& contacts, double zeta, double k_floor, double floor_reach,
                              const double* drag) {
  list_ = &list;
  contacts_ = &contacts;
  frozen_ = cells.frozen;
  k_floor_ = k_floor;
  floor_reach_ = floor_reach;
  k0_ = contacts.pair_stiffness();
  const std::size_t n = cells.size();
  z_.resize(3 * static_cast<Eigen::Index>(n));
  for (std::size_t i = 0; i < n; ++i) {
    const double l = cells.length[i];
    const double zl = zeta * l * (drag ? drag[i] : 1.0);
    z_[3 * i] = z_[3 * i + 1] = zl;
    z_[3 * i + 2] = zl * l * l / 12.0;
  }
  // Per pair: the gap, and how fast the start velocities v = Z^-1 f close it.
  const std::size_t np = list.pairs();
  gap_.assign(contacts.pair_gap.begin(), contacts.pair_gap.begin() + static_cast<std::ptrdiff_t>(np));
  closing_.resize(np);
  const std::uint32_t* __restrict pi = list.first().data();
  const std::uint32_t* __restrict pj = list.second().data();
  auto vel = [&](std::size_t i, int k) {
    if (frozen_[i]) return 0.0;
    const double f = k == 0 ? contacts.fx[i] : k == 1 ? contacts.fy[i] : contacts.torque[i];
    return f / z_[3 * static_cast<Eigen::Index>(i) + k];
  };
  for (std::size_t p = 0; p < np; ++p) {
    const std::size_t i = pi[p], j = pj[p];
    const double rate = contacts.pair_nx[p] * (vel(i, 0) - vel(j, 0)) + contacts.pair_ny[p] * (vel(i, 1) - vel(j, 1)) +
                        contacts.pair_lever_i[p] * vel(i, 2) - contacts.pair_lever_j[p] * vel(j, 2);
    closing_[p] = std::max(0.0, -rate);
  }
}

void ContactOperator::set_scale(double c, double dt) {
  c_ = c;
  const std::size_t np = k0_.size();
  k_.resize(np);
  for (std::size_t p = 0; p < np; ++p)
    k_[p] = gap_[p] < floor_reach_ + kAnticipation * dt * closing_[p] ? std::max(k0_[p], k_floor_) : k0_[p];
  // Diagonal blocks of K: sum_p k_p g_i g_i^T over i's pairs (and the wall).
  const std::size_t n = frozen_.size();
  const HertzContacts& contacts = *contacts_;
  kblk_.assign(6 * n, 0.0);
  const auto& pi = list_->first();
  const auto& pj = list_->second();
  auto add = [&](std::size_t i, double kk, double nx, double ny, double lv) {
    double* b = &kblk_[6 * i];
    b[0] += kk * nx * nx; b[1] += kk * nx * ny; b[2] += kk * nx * lv;
    b[3] += kk * ny * ny; b[4] += kk * ny * lv; b[5] += kk * lv * lv;
  };
  for (std::size_t p = 0; p < np; ++p) {
    const double kk = k_[p];
    if (kk == 0) continue;
    add(pi[p], kk, contacts.pair_nx[p], contacts.pair_ny[p], contacts.pair_lever_i[p]);
    add(pj[p], kk, contacts.pair_nx[p], contacts.pair_ny[p], contacts.pair_lever_j[p]);
  }
  for (std::size_t i = 0; i < contacts.wall_k.size(); ++i)
    if (contacts.wall_k[i] > 0) add(i, contacts.wall_k[i], 0.0, 1.0, contacts.wall_lever[i]);
  binv_.assign(6 * n, 0.0);
#pragma omp parallel for schedule(static) if (n >= kParallelMinItems)
  for (std::size_t i = 0; i < n; ++i) {
    double* o = &binv_[6 * i];
    if (frozen_[i]) { o[0] = o[3] = o[5] = 1; continue; }
    const double* b = &kblk_[6 * i];
    // Symmetric [[A B C] [B D E] [C E F]]: inverse by cofactors.
    const double A = z_[3 * i] + c * b[0], B = c * b[1], C = c * b[2];
    const double D = z_[3 * i + 1] + c * b[3], E = c * b[4], F = z_[3 * i + 2] + c * b[5];
    const double c00 = D * F - E * E, c01 = C * E - B * F, c02 = B * E - C * D;
    const double c11 = A * F - C * C, c12 = B * C - A * E, c22 = A * D - B * B;
    const double inv_det = 1.0 / (A * c00 + B * c01 + C * c02);
    o[0] = c00 * inv_det; o[1] = c01 * inv_det; o[2] = c02 * inv_det;
    o[3] = c11 * inv_det; o[4] = c12 * inv_det; o[5] = c22 * inv_det;
  }
}

void ContactOperator::apply(const Eigen::VectorXd& v, Eigen::VectorXd& out) {
  const NeighbourList& list = *list_;
  const HertzContacts& hc = *contacts_;
  const std::size_t np = list.pairs();
  const std::size_t n = static_cast<std::size_t>(z_.size() / 3);
  w_.resize(np);
  const std::uint32_t* __restrict pi = list.first().data();
  const std::uint32_t* __restrict pj = list.second().data();
  const double* __restrict k = k_.data();
  const double* __restrict nx = hc.pair_nx.data();
  const double* __restrict ny = hc.pair_ny.data();
  const double* __restrict li = hc.pair_lever_i.data();
  const double* __restrict lj = hc.pair_lever_j.data();
  const double* __restrict vv = v.data();
  double* __restrict w = w_.data();
  const double c = c_;
  // w_p = c k_p g_p . v (frozen cells have v = 0).
#pragma omp parallel for simd schedule(static) if (np >= kParallelMinItems)
  for (std::size_t p = 0; p < np; ++p) {
    const std::size_t i = pi[p], j = pj[p];
    const double a = nx[p] * (vv[3 * i] - vv[3 * j]) + ny[p] * (vv[3 * i + 1] - vv[3 * j + 1]) +
                     li[p] * vv[3 * i + 2] - lj[p] * vv[3 * j + 2];
    w[p] = c * k[p] * a;
  }
  out.resize(v.size());
  double* __restrict o = out.data();
  const double* __restrict z = z_.data();
  const std::uint8_t* __restrict frozen = frozen_.data();
  const std::uint32_t* __restrict start = list.cell_start().data();
  const std::uint32_t* __restrict entry = list.cell_entries().data();
  const std::size_t nb = list.cell_start().size() - 1;
  // Gather per cell in pair order (bit-identical for any thread count).
#pragma omp parallel for schedule(static) if (n >= kParallelMinItems)
  for (std::size_t i = 0; i < n; ++i) {
    double sx = 0, sy = 0, st = 0;
    if (i < nb) {
      for (std::uint32_t e = start[i]; e < start[i + 1]; ++e) {
        const std::uint32_t q = entry[e], p = q >> 1;
        const bool second = (q & 1u) != 0;
        const double wp = second ? -w[p] : w[p];
        sx += wp * nx[p];
        sy += wp * ny[p];
        st += wp * (second ? lj[p] : li[p]);
      }
    }
    o[3 * i] = z[3 * i] * vv[3 * i] + sx;
    o[3 * i + 1] = z[3 * i + 1] * vv[3 * i + 1] + sy;
    o[3 * i + 2] = z[3 * i + 2] * vv[3 * i + 2] + st;
  }
  for (std::size_t p = list.built_pairs(); p < np; ++p) {
    const std::size_t i = pi[p], j = pj[p];
    o[3 * i] += w[p] * nx[p]; o[3 * i + 1] += w[p] * ny[p]; o[3 * i + 2] += w[p] * li[p];
    o[3 * j] -= w[p] * nx[p]; o[3 * j + 1] -= w[p] * ny[p]; o[3 * j + 2] -= w[p] * lj[p];
  }
  for (std::size_t i = 0; i < hc.wall_k.size(); ++i) {
    const double kk = c * hc.wall_k[i];
    if (kk == 0) continue;
    const double a = vv[3 * i + 1] + hc.wall_lever[i] * vv[3 * i + 2];
    o[3 * i + 1] += kk * a;
    o[3 * i + 2] += kk * a * hc.wall_lever[i];
  }
  for (std::size_t i = 0; i < n; ++i)
    if (frozen[i]) { o[3 * i] = vv[3 * i]; o[3 * i + 1] = vv[3 * i + 1]; o[3 * i + 2] = vv[3 * i + 2]; }
}

void ContactOperator::precondition(const Eigen::VectorXd& r, Eigen::VectorXd& zout) const {
  const std::size_t n = binv_.size() / 6;
  zout.resize(r.size());
  const double* __restrict rr = r.data();
  double* __restrict zz = zout.data();
  const double* __restrict b = binv_.data();
#pragma omp parallel for simd schedule(static) if (n >= kParallelMinItems)
  for (std::size_t i = 0; i < n; ++i) {
    const double* o = b + 6 * i;
    const double r0 = rr[3 * i], r1 = rr[3 * i + 1], r2 = rr[3 * i + 2];
    zz[3 * i] = o[0] * r0 + o[1] * r1 + o[2] * r2;
    zz[3 * i + 1] = o[1] * r0 + o[3] * r1 + o[4] * r2;
    zz[3 * i + 2] = o[2] * r0 + o[4] * r1 + o[5] * r2;
  }
}

namespace {
double dot(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  const double* pa = a.data();
  const double* pb = b.data();
  return fixed_block_sum(static_cast<std::size_t>(a.size()), [&](std::size_t i) { return pa[i] * pb[i]; });
}
}  // namespace

CgResult conjugate_gradients(ContactOperator& A, const Eigen::VectorXd& b, Eigen::VectorXd& x,
                             double rtol, int max_iterations) {
  CgResult res;
  x.setZero(b.size());
  const double bnorm = std::sqrt(dot(b, b));
  if (bnorm == 0) { res.converged = true; return res; }
  Eigen::VectorXd r = b, z, p, q;
  A.precondition(r, z);
  p = z;
  double rz = dot(r, z);
  for (int it = 1; it <= max_iterations; ++it) {
    A.apply(p, q);
    const double pq = dot(p, q);
    if (!(pq > 0)) break;  // not SPD (non-finite input): report non-convergence
    const double alpha = rz / pq;
    x += alpha * p;
    r -= alpha * q;
    res.iterations = it;
    res.residual = std::sqrt(dot(r, r)) / bnorm;
    if (res.residual <= rtol) { res.converged = true; return res; }
    A.precondition(r, z);
    const double rz_new = dot(r, z);
    p = z + (rz_new / rz) * p;
    rz = rz_new;
  }
  return res;
}

}  // namespace colony
