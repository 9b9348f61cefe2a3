#include "engine/nutrient/field1d.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace colony {

void solve_tridiagonal(const std::vector<double>& lower, std::vector<double>& diag,
                       const std::vector<double>& upper, std::vector<double>& rhs, int n) {
  for (int i = 1; i < n; ++i) {
    const double m = lower[i] / diag[i - 1];
    diag[i] -= m * upper[i - 1];
    rhs[i] -= m * rhs[i - 1];
  }
  rhs[n - 1] /= diag[n - 1];
  for (int i = n - 2; i >= 0; --i) rhs[i] = (rhs[i] - upper[i] * rhs[i + 1]) / diag[i];
}

void Field1D::init(int n, double spacing, double c0, double D) {
  c_.assign(n, c0);
  h_ = spacing;
  c0_ = c0;
  D_ = D;
  lower_.assign(n, 0.0); diag_.assign(n, 0.0); upper_.assign(n, 0.0); rhs_.assign(n, 0.0);
  initial_ = total();
  supplied_ = 0;
}

double Field1D::total() const {
  double s = 0;
  for (double v : c_) s += v;
  return s * h_;
}

void Field1D::step(double dt, const std::vector<double>& sink, std::vector<double>& taken) {
  const int n = size();
  const double r = dt * D_ / (h_ * h_);
  for (int i = 0; i < n; ++i) {
    lower_[i] = i > 0 ? -r : 0.0;
    upper_[i] = i < n - 1 ? -r : 0.0;
    // Node 0 mirrors itself (no flux); node n - 1 couples to the reservoir.
    diag_[i] = 1.0 + (i > 0 ? r : 0.0) + r + dt * sink[i];
    rhs_[i] = c_[i];
  }
  rhs_[n - 1] += r * c0_;
  solve_tridiagonal(lower_, diag_, upper_, rhs_, n);
  taken.resize(n);
  for (int i = 0; i < n; ++i) {
    c_[i] = rhs_[i];
    taken[i] = dt * sink[i] * c_[i] * h_;
  }
  supplied_ += r * h_ * (c0_ - c_[n - 1]);
}

Field1D::Weights Field1D::weights(double x) const {
  if (!std::isfinite(x)) throw std::invalid_argument("Field1D::weights: non-finite position");
  const double g = std::clamp(x / h_ - 0.5, 0.0, static_cast<double>(size()));
  int i0 = static_cast<int>(std::floor(g));
  if (i0 >= size()) i0 = size() - 1;
  return {i0, 1.0 - (g - i0)};
}

double Field1D::sample(const Weights& w) const {
  const double c1 = w.i0 + 1 < size() ? c_[w.i0 + 1] : c0_;
  return w.w0 * c_[w.i0] + (1.0 - w.w0) * c1;
}

void Field1D::save(StateWriter& w) const {
  w.put("field1d.c", c_);
  w.put("field1d.initial", initial_);
  w.put("field1d.supplied", supplied_);
}

void Field1D::load(StateReader& r) {
  const std::size_t n = c_.size();
  r.get("field1d.c", c_);
  r.get("field1d.initial", initial_);
  r.get("field1d.supplied", supplied_);
  if (c_.size() != n) throw StateError("checkpoint state: the 1D grid has another size than the config's");
}

}  // namespace colony
