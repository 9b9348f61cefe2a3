// The pieces of the stiff-stable mechanics integrators (docs/NUMERICS.md):
//
//   rkc2   Runge-Kutta-Chebyshev, second order, damped (Sommeijer, Shampine & Verwer 1998):
//          an explicit method whose real stability interval grows as ~0.65 s^2 with the number
//          of stages s, so a step dt costs ~sqrt(dt lambda_max / 0.65) force evaluations instead
//          of dt lambda_max / 2. Embedded error estimate of the same paper.
//   ros2   Rosenbrock-W, second order, L-stable (Verwer, Spee, Blom & Hundsdorfer 1999), with
//          gamma = 1 + 1/sqrt(2): two linear solves (Z + gamma dt K) k = r per step, K the
//          Gauss-Newton contact Hessian sum_p k_p g_p g_p^T (k_p = dF/dh, g_p the gradient of
//          the contact distance in the generalised coordinates x, y, theta of both rods), Z the
//          friction (zeta l, zeta l, zeta l^3 / 12). The method stays second order for any K
//          (a W-method), so K is assembled once per step from the start geometry, matrix-free.
//          Solved by conjugate gradients with a 3x3 block-Jacobi preconditioner.
//
// The generalised coordinates of a step are displacements from the pose at its start:
// (dx, dy, theta) per cell, axis u = (u0 + theta u0_perp) / sqrt(1 + theta^2), the same
// first-order rotation explicit Euler uses.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "engine/core/config.hpp"
#include "engine/mechanics/cells.hpp"
#include "engine/mechanics/contact_forces.hpp"
#include "engine/mechanics/neighbour_list.hpp"

namespace colony {

// RKC with s stages: Y_1 = mut_1 dt F_0; Y_j = mu_j Y_(j-1) + nu_j Y_(j-2) + mut_j dt F(Y_(j-1))
// + gt_j dt F_0 (displacements from Y_0 = 0, so the (1 - mu - nu) Y_0 term vanishes). RKC1 has
// gt_j = 0.
struct RkcCoefficients {
  int stages = 0;
  int order = 2;                        // 2: RKC2, 1: RKC1
  double damping = 0;                   // eps
  std::vector<double> mu, nu, mut, gt;  // index j = 1..s (index 0 unused)
  double stability_bound = 0;           // the real interval [-bound, 0] is stable
  // RKC1: its local error is error_factor dt^2 y'' (= (1 - R''(0)) / 2, R the stability
  // polynomial), estimated as error_factor dt (F_n+1 - F_n). Unused by RKC2.
  double error_factor = 0;
};
// Damping eps: w0 = 1 + eps / s^2. Sommeijer et al. take eps = 2/13; a larger eps damps stiff
// modes harder per step (|R(z)| <= a_s + b_s away from z = 0: 0.95 at 2/13, 0.86 at 0.5) at a
// slightly shorter interval per stage (beta ~ 0.65 s^2 at 2/13, 0.62 s^2 at 0.5): docs/NUMERICS.md.
inline constexpr double kRkcDampingSommeijer = 2.0 / 13.0;
RkcCoefficients rkc2_coefficients(int s, double damping = kRkcDampingSommeijer);
// Fewest stages (>= 2) whose stability interval covers dt * rho, rho the spectral radius.
int rkc2_stages(double dt_rho, double damping = kRkcDampingSommeijer);
// RKC1, the first-order damped Chebyshev method (Verwer 1996, Appl. Numer. Math. 22, 359):
// R(z) = T_s(w0 + w1 z) / T_s(w0), w1 = T_s(w0) / T_s'(w0). Its
// real stability interval is ~2 tanh(sqrt(2 eps)) / sqrt(2 eps) s^2 (~(2 - 4 eps / 3) s^2 for small
// eps), 2.9x RKC2's per stage at equal damping of the stiff modes (eps 0.15 here against 0.5
// there: docs/NUMERICS.md).
RkcCoefficients rkc1_coefficients(int s, double damping = kRkc1Damping);
int rkc1_stages(double dt_rho, double damping = kRkc1Damping);

// The SPD matrix A = Z + c K (c = gamma dt) on the 3 n generalised coordinates, K the
// Gauss-Newton contact Hessian from HertzContacts' per-pair data (compute() with keep_jacobian).
// K leaves out the geometric terms, among them the rotational stiffness of the contact model's
// blends (tried on the diagonal: it made the filtered error estimate blind to rotation errors,
// docs/NUMERICS.md). Frozen cells' rows are the identity (their displacement is held at 0). capture() copies the
// pair stiffnesses and gaps (a later compute() overwrites them); the normals, levers and wall
// terms are read from `contacts` in place by set_scale() and apply(), so compute() must run
// with keep_jacobian off from capture() until the operator is done with.
class ContactOperator {
 public:
  // k_floor: the least stiffness given to a listed pair that is near contact (Pa um). A
  // linearly implicit step sees only the contacts in K: with k = 0 for a pair that is about to
  // touch, a pushed cell moves into its neighbour unresisted within the step. A pair is near when
  // its gap is below floor_reach plus ten times the distance it closes over the step at the start
  // velocities Z^-1 f (set_scale's dt): what the step could bring into contact, and nothing
  // else, so that K, and the result, do not depend on the list's skin (while that reach is
  // inside the skin). A floor on every listed pair made ros2's answer depend on the skin and
  // over-damped it (docs/NUMERICS.md). The W-method stays second order for any K; a floor only
  // makes it more damped where pairs are near.
  // drag: per-cell multiple of zeta (null: 1).
  void capture(const Cells& cells, const NeighbourList& list, const HertzContacts& contacts, double zeta,
               double k_floor = 0, double floor_reach = 0, const double* drag = nullptr);
  // c = gamma dt; dt for the near-contact test; builds K's diagonal blocks and the block-Jacobi
  // preconditioner.
  void set_scale(double c, double dt);
  void apply(const Eigen::VectorXd& v, Eigen::VectorXd& out);
  void precondition(const Eigen::VectorXd& r, Eigen::VectorXd& z) const;
  const Eigen::VectorXd& friction() const { return z_; }  // Z, 3 n

 private:
  const NeighbourList* list_ = nullptr;
  const HertzContacts* contacts_ = nullptr;
  std::vector<std::uint8_t> frozen_;
  double c_ = 0;
  Eigen::VectorXd z_;          // friction diagonal
  std::vector<double> kblk_;   // per cell, sum_p k_p g_i g_i^T (6 entries, symmetric)
  std::vector<double> binv_;   // per cell, the inverse of Z_i + c kblk_i
  std::vector<double> k0_;     // per pair dF/dh at capture
  std::vector<double> gap_;    // per pair gap at capture (um)
  std::vector<double> closing_;  // per pair closing speed at the start velocities (um/h, >= 0)
  std::vector<double> k_;      // per pair stiffness used: k0_, or the floor for a near pair
  double k_floor_ = 0, floor_reach_ = 0;
  std::vector<double> w_;      // per pair scratch
};

struct CgResult {
  int iterations = 0;
  double residual = 0;  // final ||r|| / ||b||
  bool converged = false;
};
// Preconditioned conjugate gradients for A x = b from x = 0; stops at ||r|| <= rtol ||b||.
CgResult conjugate_gradients(ContactOperator& A, const Eigen::VectorXd& b, Eigen::VectorXd& x,
                             double rtol, int max_iterations);

}  // namespace colony
