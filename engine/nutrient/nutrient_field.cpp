#include "engine/core/parallel.hpp"
#include "engine/nutrient/nutrient_field.hpp"

#include <Eigen/SparseCore>
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <omp.h>

namespace colony {

void NutrientField::init_strip(double width, double spacing, double y_lo, int ny, double c0,
                               double D) {
  geometry_ = Geometry::Strip;
  nx_ = std::max(3, static_cast<int>(std::lround(width / spacing)));
  h_ = width / nx_;
  x_lo_ = 0;
  y_lo_ = y_lo;
  ny_ = std::max(1, ny);
  c0_ = c0;
  D_ = D;
  c_.assign(static_cast<std::size_t>(nx_) * ny_, c0);
  initial_ = total();
  supplied_ = removed_ = 0;
}

void NutrientField::init_box(double x_lo, double y_lo, int nx, int ny, double spacing, double c0,
                             double D) {
  geometry_ = Geometry::Box;
  nx_ = std::max(1, nx);
  ny_ = std::max(1, ny);
  h_ = spacing;
  x_lo_ = x_lo;
  y_lo_ = y_lo;
  c0_ = c0;
  D_ = D;
  c_.assign(static_cast<std::size_t>(nx_) * ny_, c0);
  initial_ = total();
  supplied_ = removed_ = 0;
}

void NutrientField::init_agar(double x_lo, int nx, int ny, double spacing, double c0, double D,
                              double uptake_height) {
  init_box(x_lo, -ny * spacing, nx, ny, spacing, c0, D);
  geometry_ = Geometry::Agar;
  uptake_height_ = uptake_height;
  contact_uptake_ = false;
}

void NutrientField::set_contact_uptake(double diameter, double range) {
  contact_uptake_ = true;
  diameter_ = diameter;
  uptake_height_ = 0.5 * diameter + range;
}

void NutrientField::take_uptake(const std::vector<Stencil>& st, const std::vector<double>& demand,
                                std::vector<double>& granted) {
  const std::size_t n = st.size();
  if (quasi_static_) {
    granted.resize(n);
    double sum = 0;  // in cell order: the same sum for any thread count
    for (std::size_t i = 0; i < n; ++i) {
      granted[i] = std::max(0.0, demand[i]);
      sum += granted[i];
    }
    supplied_ += sum;
    return;
  }
  const double area = h_ * h_, inv_area = 1.0 / area;
  if (demand_.size() != c_.size()) demand_.assign(c_.size(), 0.0);
  // 1. Total demand per grid cell (serial: fixed order), remembering which cells were asked.
  touched_.clear();
  for (std::size_t i = 0; i < n; ++i) {
    if (demand[i] <= 0) continue;
    for (int k = 0; k < 4; ++k) {
      const std::int32_t a = st[i].node[k];
      if (a < 0) continue;
      if (demand_[a] == 0) touched_.push_back(a);
      demand_[a] += st[i].w[k] * demand[i];
    }
  }
  // 2. What each cell gets: its share, scaled down where the grid cell cannot meet the demand.
  granted.resize(n);
  reservoir_part_.resize(n);
#pragma omp parallel for schedule(static) if (n >= kParallelMinItems)
  for (std::size_t i = 0; i < n; ++i) {
    double g = 0, from_reservoir = 0;
    if (demand[i] > 0) {
      for (int k = 0; k < 4; ++k) {
        const std::int32_t a = st[i].node[k];
        const double part = st[i].w[k] * demand[i];
        if (a >= 0) {
          const double have = c_[a] * area;
          g += demand_[a] > have ? part * (have / demand_[a]) : part;
        } else if (a == kReservoir) {
          g += part;
          from_reservoir += part;
        }
      }
    }
    granted[i] = g;
    reservoir_part_[i] = from_reservoir;
  }
  double from_reservoir = 0;  // in cell order: the same sum for any thread count
  for (std::size_t i = 0; i < n; ++i) from_reservoir += reservoir_part_[i];
  // 3. Take it from the grid: each grid cell loses min(demand, content).
  for (const std::int32_t a : touched_) {
    const double have = c_[a] * area;
    c_[a] = demand_[a] > have ? 0.0 : c_[a] - demand_[a] * inv_area;
    demand_[a] = 0;
  }
  supplied_ += from_reservoir;
}

namespace {
// Thomas factorisation of tridiag(-r, diag, -r), reused for every row or column of a sweep.
void factor_tridiagonal(const std::vector<double>& diag, double r, std::vector<double>& inv,
                        std::vector<double>& cp) {
  const std::size_t n = diag.size();
  inv.resize(n);
  cp.resize(n);
  inv[0] = 1 / diag[0];
  cp[0] = -r * inv[0];
  for (std::size_t i = 1; i < n; ++i) {
    inv[i] = 1 / (diag[i] + r * cp[i - 1]);
    cp[i] = -r * inv[i];
  }
}
}  // namespace

void NutrientField::diffuse(double dt) {
  const double r = D_ * dt / (h_ * h_);
  sweep_x(r);
  sweep_y(r);
}

// Solves (1 + 2r) c_i - r c_{i-1} - r c_{i+1} = c_i^old along each row. Strip rows are
// periodic (Sherman-Morrison on the Thomas solve); box rows end on Dirichlet faces at h/2.
void NutrientField::sweep_x(double r) {
  const int n = nx_;
  const double area = h_ * h_;
  std::vector<double>& cp = work_a_;
  std::vector<double>& z = work_b_;
  z.assign(n, 0.0);
  std::vector<double> diag(n, 1 + 2 * r), inv(n);
  double gamma = 0, vz = 0;
  const bool periodic = geometry_ == Geometry::Strip;
  if (periodic) {
    gamma = -diag[0];
    diag[0] -= gamma;
    diag[n - 1] -= r * r / gamma;
  } else {
    diag[0] += r;       // 1 + 3r: face at h/2 with coefficient 2r
    diag[n - 1] += r;
    if (n == 1) diag[0] = 1 + 4 * r;
  }
  factor_tridiagonal(diag, r, inv, cp);
  auto solve = [&](double* d) {
    d[0] *= inv[0];
    for (int i = 1; i < n; ++i) d[i] = (d[i] + r * d[i - 1]) * inv[i];
    for (int i = n - 2; i >= 0; --i) d[i] -= cp[i] * d[i + 1];
  };
  if (periodic) {
    // z solves B z = u, u = (gamma, 0, ..., 0, -r); v = (1, 0, ..., 0, -r / gamma).
    z[0] = gamma; z[n - 1] = -r;
    solve(z.data());
    vz = z[0] - r / gamma * z[n - 1];
  }
  // Rows are independent: threaded over rows, the inflow summed in row order after.
  row_inflow_.assign(static_cast<std::size_t>(ny_), 0.0);
  double* __restrict row_in = row_inflow_.data();
  const double c0 = c0_;
  const std::size_t cells = static_cast<std::size_t>(ny_) * static_cast<std::size_t>(n);
#pragma omp parallel for schedule(static) if (cells >= kParallelMinItems)
  for (int iy = 0; iy < ny_; ++iy) {
    double* row = &c_[static_cast<std::size_t>(iy) * n];
    if (periodic) {
      solve(row);
      const double vy = row[0] - r / gamma * row[n - 1];
      const double fac = vy / (1 + vz);
      for (int i = 0; i < n; ++i) row[i] -= fac * z[i];
    } else {
      row[0] += 2 * r * c0;
      if (n > 1) row[n - 1] += 2 * r * c0; else row[0] += 2 * r * c0;
      solve(row);
      row_in[iy] = 2 * r * (c0 - row[0]) + 2 * r * (c0 - row[n - 1]);
    }
  }
  double inflow = 0;
  for (int iy = 0; iy < ny_; ++iy) inflow += row_in[iy];
  supplied_ += inflow * area;
}

// Columns, all at once row by row (the inner loop runs along x and vectorises).
void NutrientField::sweep_y(double r) {
  const int n = ny_, m = nx_;
  const double area = h_ * h_;
  std::vector<double> diag(n, 1 + 2 * r), inv(n), cp(n);
  if (geometry_ == Geometry::Strip) {
    diag[0] = 1 + r;  // no-flux face below
    diag[n - 1] += r; // Dirichlet face above
    if (n == 1) diag[0] = 1 + 2 * r;
  } else if (geometry_ == Geometry::Agar) {
    diag[0] += r;         // Dirichlet face below
    diag[n - 1] = 1 + r;  // the surface: no flux
    if (n == 1) diag[0] = 1 + 2 * r;
  } else {
    diag[0] += r;
    diag[n - 1] += r;
    if (n == 1) diag[0] = 1 + 4 * r;
  }
  factor_tridiagonal(diag, r, inv, cp);
  const bool bottom_dirichlet = geometry_ != Geometry::Strip;
  const bool top_dirichlet = geometry_ != Geometry::Agar;
  double* c = c_.data();
  auto rowp = [&](int iy) { return c + static_cast<std::size_t>(iy) * m; };
  // Columns are independent: each thread sweeps its own block of them (of whole cache lines),
  // row by row.
  const std::size_t cells = static_cast<std::size_t>(n) * static_cast<std::size_t>(m);
  const double c0 = c0_;
#pragma omp parallel if (cells >= kParallelMinItems)
  {
    const int T = omp_get_num_threads(), t = omp_get_thread_num();
    const int blocks = (m + 7) / 8;
    const int x0 = std::min(m, 8 * (blocks * t / T)), x1 = std::min(m, 8 * (blocks * (t + 1) / T));
    for (int ix = x0; ix < x1; ++ix) {
      if (top_dirichlet) rowp(n - 1)[ix] += 2 * r * c0;
      if (bottom_dirichlet) rowp(0)[ix] += 2 * r * c0;
    }
    {
      double* d0 = rowp(0);
      for (int ix = x0; ix < x1; ++ix) d0[ix] *= inv[0];
    }
    for (int iy = 1; iy < n; ++iy) {
      double* d = rowp(iy);
      const double* dp = rowp(iy - 1);
      const double iv = inv[iy];
      for (int ix = x0; ix < x1; ++ix) d[ix] = (d[ix] + r * dp[ix]) * iv;
    }
    for (int iy = n - 2; iy >= 0; --iy) {
      double* d = rowp(iy);
      const double* dn = rowp(iy + 1);
      const double cc = cp[iy];
      for (int ix = x0; ix < x1; ++ix) d[ix] -= cc * dn[ix];
    }
  }
  double inflow = 0;
  const double* top = rowp(n - 1);
  if (top_dirichlet)
    for (int ix = 0; ix < m; ++ix) inflow += 2 * r * (c0_ - top[ix]);
  if (bottom_dirichlet) {
    const double* bot = rowp(0);
    for (int ix = 0; ix < m; ++ix) inflow += 2 * r * (c0_ - bot[ix]);
  }
  supplied_ += inflow * area;
}

namespace {
// Dot products in a plain loop, in index order: the same sums for any thread count (and no
// Eigen reduction, whose AVX-512 path trips GCC 12's -Wmaybe-uninitialized).
double dot(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  double s = 0;
  for (Eigen::Index i = 0; i < a.size(); ++i) s += a[i] * b[i];
  return s;
}

double max_abs(const Eigen::VectorXd& a) {
  double m = 0;
  for (Eigen::Index i = 0; i < a.size(); ++i) m = std::max(m, std::fabs(a[i]));
  return m;
}

struct LinearSolve {
  int iterations = 0;
  bool converged = false;
};

// The preconditioner: the matrix restricted to each grid column (its y couplings and its
// diagonal, x couplings dropped), solved exactly by the Thomas algorithm. The strip's field
// varies mostly along y, so this captures the long, slow modes an incomplete LU handles
// poorly, at O(N) per application.
class ColumnPreconditioner {
 public:
  ColumnPreconditioner(const Eigen::SparseMatrix<double, Eigen::RowMajor>& J, int nx, int ny) : nx_(nx), ny_(ny) {
    const Eigen::Index N = J.rows();
    lower_.assign(N, 0.0); upper_.assign(N, 0.0); inv_.assign(N, 0.0); cp_.assign(N, 0.0);
    std::vector<double> diag(N, 0.0);
    for (Eigen::Index k = 0; k < N; ++k)
      for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(J, k); it; ++it) {
        if (it.col() == k) diag[k] = it.value();
        else if (it.col() == k - nx && nx > 0 && k >= nx) lower_[k] = it.value();
        else if (it.col() == k + nx) upper_[k] = it.value();
      }
    for (int i = 0; i < nx; ++i) {  // factor each column: inv = 1 / pivot, cp = upper / pivot
      double prev_cp = 0;
      for (int j = 0; j < ny; ++j) {
        const std::size_t k = static_cast<std::size_t>(j) * nx + i;
        const double pivot = diag[k] - (j > 0 ? lower_[k] * prev_cp : 0.0);
        inv_[k] = 1.0 / pivot;
        cp_[k] = upper_[k] * inv_[k];
        prev_cp = cp_[k];
      }
    }
  }
  Eigen::VectorXd solve(const Eigen::VectorXd& b) const {
    Eigen::VectorXd x(b.size());
    for (int i = 0; i < nx_; ++i) {
      for (int j = 0; j < ny_; ++j) {
        const std::size_t k = static_cast<std::size_t>(j) * nx_ + i;
        x[k] = (b[k] - (j > 0 ? lower_[k] * x[k - nx_] : 0.0)) * inv_[k];
      }
      for (int j = ny_ - 2; j >= 0; --j) {
        const std::size_t k = static_cast<std::size_t>(j) * nx_ + i;
        x[k] -= cp_[k] * x[k + nx_];
      }
    }
    return x;
  }

 private:
  int nx_, ny_;
  std::vector<double> lower_, upper_, inv_, cp_;
};

// Right-preconditioned BiCGSTAB (van der Vorst 1992) for J x = -r from x = 0, to
// |J x + r| <= rtol |r|.
template <class Matrix, class Preconditioner>
LinearSolve bicgstab(const Matrix& J, const Preconditioner& M, const Eigen::VectorXd& r, Eigen::VectorXd& x, double rtol,
                     int max_iterations) {
  LinearSolve out;
  const Eigen::Index n = r.size();
  x.setZero(n);
  Eigen::VectorXd res = -r, r0 = res, p = Eigen::VectorXd::Zero(n), v = Eigen::VectorXd::Zero(n), y, z, s, t;
  const double target = rtol * rtol * dot(r, r);
  if (dot(r, r) == 0) { out.converged = true; return out; }
  double rho = 1, alpha = 1, omega = 1;
  for (int it = 1; it <= max_iterations; ++it) {
    const double rho_new = dot(r0, res);
    if (rho_new == 0 || omega == 0) break;
    const double beta = (rho_new / rho) * (alpha / omega);
    rho = rho_new;
    p = res + beta * (p - omega * v);
    y = M.solve(p);
    v = J * y;
    const double r0v = dot(r0, v);
    if (r0v == 0) break;
    alpha = rho / r0v;
    s = res - alpha * v;
    x += alpha * y;
    out.iterations = it;
    if (dot(s, s) <= target) { out.converged = true; break; }
    z = M.solve(s);
    t = J * z;
    const double tt = dot(t, t);
    omega = tt > 0 ? dot(t, s) / tt : 0.0;
    x += omega * z;
    res = s - omega * t;
    if (dot(res, res) <= target) { out.converged = true; break; }
  }
  for (Eigen::Index i = 0; i < n && out.converged; ++i) out.converged = std::isfinite(x[i]);
  return out;
}
}  // namespace

NutrientField::SteadySolve NutrientField::solve_steady(const std::vector<Stencil>& st, const std::vector<double>& rate,
                                                       double c_half, double speed, double tolerance) {
  if (geometry_ != Geometry::Strip) throw std::logic_error("solve_steady on a box or agar field");
  using SpMat = Eigen::SparseMatrix<double, Eigen::RowMajor>;
  using Triplet = Eigen::Triplet<double>;
  const int nx = nx_, ny = ny_;
  const Eigen::Index N = static_cast<Eigen::Index>(nx) * ny;
  const double D = D_, h = h_, v = std::max(0.0, speed);
  // Face value between rows j and j + 1: alpha c_j + (1 - alpha) c_(j+1) (the flow runs to -y).
  const double alpha = v * h <= 2 * D ? 0.5 : 0.0;
  // The residual, per node (c um^2 / h): R = A c - b + U(c), with A the diffusion and
  // advection of the node's finite volume (times h^2), b the c0 terms of the top face.
  std::vector<Triplet> lin;
  lin.reserve(static_cast<std::size_t>(5 * N));
  Eigen::VectorXd b = Eigen::VectorXd::Zero(N);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const Eigen::Index k = static_cast<Eigen::Index>(j) * nx + i;
      double diag = 2 * D;  // the two x faces (periodic)
      lin.emplace_back(k, static_cast<Eigen::Index>(j) * nx + (i + nx - 1) % nx, -D);
      lin.emplace_back(k, static_cast<Eigen::Index>(j) * nx + (i + 1) % nx, -D);
      if (j + 1 < ny) {  // top face: diffusion, and h v c_f flowing in
        diag += D - h * v * alpha;
        lin.emplace_back(k, k + nx, -D - h * v * (1 - alpha));
      } else {  // the c0 face at h / 2
        diag += 2 * D;
        b[k] += 2 * D * c0_ + h * v * c0_;
      }
      if (j > 0) {  // bottom face: diffusion, and h v c_f flowing out
        diag += D + h * v * (1 - alpha);
        lin.emplace_back(k, k - nx, -D + h * v * alpha);
      } else {  // no diffusive flux; the advected nutrient leaves with the node's value
        diag += h * v;
      }
      lin.emplace_back(k, k, diag);
    }
  SpMat A(N, N);
  A.setFromTriplets(lin.begin(), lin.end());

  Eigen::Map<Eigen::VectorXd> c(c_.data(), N);
  const double before = total();
  const std::size_t n = st.size();
  std::vector<double> fprime(n);
  auto uptake = [&](Eigen::VectorXd& U) {  // U(c) on the nodes, and f'(c_i) per cell
    U.setZero(N);
    for (std::size_t q = 0; q < n; ++q) {
      if (rate[q] <= 0) continue;
      // f(max(c, 0)): monotone in c, so the steady problem has one solution, which may dip a
      // rounding-sized amount below zero inside an eating colony (the uptake couplings are
      // not an M-matrix); clamping c itself in the iteration would keep Newton from it.
      const double raw = sample(st[q]);
      const double cq = std::max(0.0, raw);
      fprime[q] = raw > 0 ? c_half / ((c_half + cq) * (c_half + cq)) : 0.0;
      const double u = rate[q] * cq / (c_half + cq);
      for (int a = 0; a < 4; ++a)
        if (st[q].node[a] >= 0) U[st[q].node[a]] += st[q].w[a] * u;
    }
  };
  SteadySolve out;
  Eigen::VectorXd U, R, delta;
  std::vector<Triplet> jac;
  uptake(U);
  R = A * c - b + U;  // then kept current by the line search
  for (int it = 0; it < 50; ++it) {
    jac = lin;
    for (std::size_t q = 0; q < n; ++q) {
      if (rate[q] <= 0) continue;
      const double g = rate[q] * fprime[q];
      for (int a = 0; a < 4; ++a) {
        const std::int32_t ka = st[q].node[a];
        if (ka < 0) continue;
        for (int e = 0; e < 4; ++e)
          if (st[q].node[e] >= 0) jac.emplace_back(ka, st[q].node[e], g * st[q].w[a] * st[q].w[e]);
      }
    }
    SpMat J(N, N);
    J.setFromTriplets(jac.begin(), jac.end());
    const ColumnPreconditioner M(J, nx, ny);
    const LinearSolve ls = bicgstab(J, M, R, delta, 1e-8, 2000);
    out.linear_iterations += ls.iterations;
    if (!ls.converged) break;
    // Damped: the step is halved until the residual's largest entry falls (the full Newton step
    // from above a concave uptake overshoots, and can cycle about f's kink at c = 0).
    const double r_now = max_abs(R);
    double step = 2.0;
    const Eigen::VectorXd start = c;
    for (int half = 0; half < 30; ++half) {
      step *= 0.5;
      c = start + step * delta;
      uptake(U);
      R = A * c - b + U;
      if (max_abs(R) < r_now || r_now == 0) break;
    }
    const double change = step * max_abs(delta);
    out.newton_iterations = it + 1;
    out.last_update = change / c0_;
    if (out.last_update <= tolerance) { out.converged = true; break; }
  }
  for (Eigen::Index k = 0; k < N; ++k) c[k] = std::max(0.0, c[k]);  // those dips, ~1e-12 c0
  supplied_ += total() - before;
  quasi_static_ = true;
  return out;
}

void NutrientField::move_strip(int add, int drop) {
  if (geometry_ != Geometry::Strip) throw std::logic_error("move_strip on a box field");
  const double area = h_ * h_;
  const std::size_t m = static_cast<std::size_t>(nx_);
  drop = std::clamp(drop, 0, ny_ + std::max(add, 0) - 1);
  if (add > 0) {
    c_.resize(c_.size() + m * add, c0_);
    supplied_ += c0_ * area * static_cast<double>(m * add);
    ny_ += add;
  }
  if (drop > 0) {
    double gone = 0;
    for (std::size_t a = 0; a < m * drop; ++a) gone += c_[a];
    removed_ += gone * area;
    c_.erase(c_.begin(), c_.begin() + static_cast<std::ptrdiff_t>(m * drop));
    ny_ -= drop;
    y_lo_ += drop * h_;
  }
}

void NutrientField::extend_box(int margin) {
  if (geometry_ == Geometry::Strip) throw std::logic_error("extend_box on a strip field");
  if (margin <= 0) return;
  const bool agar = geometry_ == Geometry::Agar;  // the surface row stays on top
  const int nx = nx_ + 2 * margin, ny = ny_ + (agar ? 1 : 2) * margin;
  std::vector<double> c(static_cast<std::size_t>(nx) * ny, c0_);
  for (int iy = 0; iy < ny_; ++iy)
    for (int ix = 0; ix < nx_; ++ix)
      c[static_cast<std::size_t>(iy + margin) * nx + ix + margin] =
          c_[static_cast<std::size_t>(iy) * nx_ + ix];
  supplied_ += c0_ * h_ * h_ * (static_cast<double>(nx) * ny - static_cast<double>(nx_) * ny_);
  c_.swap(c);
  nx_ = nx;
  ny_ = ny;
  x_lo_ -= margin * h_;
  y_lo_ -= margin * h_;
}

void NutrientField::extend_box_to(double have, double need) {
  if (need <= have) return;
  extend_box(static_cast<int>(std::ceil((need - have) / h_)) + static_cast<int>(std::ceil(0.25 * have / h_)));
}

double NutrientField::total() const {
  double s = 0;
  for (double v : c_) s += v;
  return s * h_ * h_;
}

void NutrientField::save(StateWriter& w) const {
  w.put("field.nx", nx_); w.put("field.ny", ny_); w.put("field.h", h_);
  w.put("field.x_lo", x_lo_); w.put("field.y_lo", y_lo_);
  w.put("field.quasi_static", quasi_static_);
  w.put("field.c", c_);
  w.put("field.initial", initial_); w.put("field.supplied", supplied_); w.put("field.removed", removed_);
}

void NutrientField::load(StateReader& r) {
  r.get("field.nx", nx_); r.get("field.ny", ny_); r.get("field.h", h_);
  r.get("field.x_lo", x_lo_); r.get("field.y_lo", y_lo_);
  r.get("field.quasi_static", quasi_static_);
  r.get("field.c", c_);
  r.get("field.initial", initial_); r.get("field.supplied", supplied_); r.get("field.removed", removed_);
  if (c_.size() != static_cast<std::size_t>(nx_) * static_cast<std::size_t>(ny_))
    throw StateError("checkpoint state: the nutrient grid does not match its size");
  demand_.assign(c_.size(), 0.0);  // all zeros between calls
}

}  // namespace colony
