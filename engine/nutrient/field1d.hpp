// The nutrient c(x) of the 1D scenes on a cell-centred grid over [0, L]: no flux at x = 0 (the
// back of the colony), a c0 reservoir one node beyond x = L.
//
// One step is backward Euler for diffusion with the Monod uptake linearised at the old value,
// f(c) ~ c^(n+1) / (c_half + c^n), so the uptake is a linear sink a_i c_i^(n+1):
//   (c_i^(n+1) - c_i^n) / dt = D (c_(i+1) - 2 c_i + c_(i-1))^(n+1) / h^2 - a_i c_i^(n+1).
// The matrix is an M-matrix (c >= 0 whatever dt) and the tridiagonal solve is direct, so what
// the grid loses is, to rounding, the uptake it reports plus the flux from the reservoir it
// tallies: nutrient consumed = initial + supplied - total().
#pragma once

#include <vector>

#include "engine/output/state_archive.hpp"

namespace colony {

class Field1D {
 public:
  void init(int n, double spacing, double c0, double D);

  // sink[i] = a_i (1/h). taken[i] receives the nutrient removed from node i over dt (c um).
  void step(double dt, const std::vector<double>& sink, std::vector<double>& taken);

  // Linear interpolation between node centres: node i0 has weight w0, node i0 + 1 weight 1 - w0
  // (i0 + 1 == size() is the reservoir). x is clamped to [h/2, L + h/2].
  struct Weights {
    int i0;
    double w0;
  };
  Weights weights(double x) const;
  double sample(const Weights& w) const;
  double sample(double x) const { return sample(weights(x)); }

  int size() const { return static_cast<int>(c_.size()); }
  double spacing() const { return h_; }
  double length() const { return h_ * static_cast<double>(c_.size()); }
  double x(int i) const { return (i + 0.5) * h_; }
  double c0() const { return c0_; }
  const std::vector<double>& values() const { return c_; }
  double total() const;  // sum of c h, c um
  double initial() const { return initial_; }
  double supplied() const { return supplied_; }
  double consumed() const { return initial_ + supplied_ - total(); }

  // The values and tallies, exactly (checkpoints); the grid comes from the config.
  void save(StateWriter& w) const;
  void load(StateReader& r);

 private:
  std::vector<double> c_, lower_, diag_, upper_, rhs_;
  double h_ = 1, c0_ = 1, D_ = 1, initial_ = 0, supplied_ = 0;
};

// Solves a tridiagonal system in place (Thomas algorithm; the matrices here are diagonally
// dominant, so no pivoting is needed): lower[i] x[i-1] + diag[i] x[i] + upper[i] x[i+1] = rhs[i].
// rhs receives x; diag is overwritten.
void solve_tridiagonal(const std::vector<double>& lower, std::vector<double>& diag,
                       const std::vector<double>& upper, std::vector<double>& rhs, int n);

}  // namespace colony
