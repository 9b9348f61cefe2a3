// The engine's run configuration: plain typed values, already validated by api/run_spec.
// Units: length um, time h, stress Pa, nutrient in units of its own (c0 is typically 1).
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>

namespace colony {

enum class SceneKind {
  Strip2D,                    // 2D agents, periodic strip, co-moving window
  Radial2D,                   // 2D agents from one cell
  Vertical2D,                 // 2D agents in the xz plane on a substrate, nutrient in z < 0
  Agents1D,                   // rods on a line
  Continuum1DIncompressible,  // paper Eqs. (1)-(2)
  Continuum1DCompressible,    // paper Eqs. (6)-(8)
};
enum class IntegratorKind {
  ExplicitEuler,  // fixed dt: the field's reference method
  AdaptiveEuler,  // explicit Euler, dt bounded by displacement and a stability estimate
  ImplicitEuler,  // backward Euler, Newton on the banded Jacobian (agents1d: tridiagonal)
  Rkc2,           // Runge-Kutta-Chebyshev, 2nd order, stages from the stiffness, error-controlled
  Rkc1,           // Runge-Kutta-Chebyshev, 1st order: 2.9x rkc2's stability interval per stage
  Ros2,           // Rosenbrock-W, 2nd order, L-stable, matrix-free CG, error-controlled
};

// rkc1's default damping: it damps the stiff modes as hard as rkc2's 0.5 (engine/mechanics/stiff.hpp).
inline constexpr double kRkc1Damping = 0.15;

struct PhysicsParams {
  double E = 4e6;            // Hertz modulus, Pa
  double zeta = 200;         // friction per unit length, Pa h
  double phi = 10;           // maximal growth rate, 1/h
  double k = 5;              // nutrient uptake per unit biomass density, c/h
  double D = 100;            // nutrient diffusivity, um^2/h
  double c0 = 1;             // nutrient far ahead of the front
  double c_half = 0.1;       // Monod half-saturation concentration
  double aspect_ratio = 4;   // l_max / d
  double division_noise = 0.1;          // sigma_div: l_div = l_max (1 + sigma xi), xi in [-1,1]
  double division_angle_noise = 0.00314159;  // eps: daughters turned by U[-eps, eps], rad
  double width = 100;        // strip width, um (strip2d)
  double diameter = 1;       // d, um (fixed by the model)
  double rho0 = 1;           // close-packed biomass per unit area (2D) or length (1D)
  // vertical2d: constant attractive forces within `adhesion_range` of contact (gap between
  // surfaces 0 < gap < range, and through any overlap), Pa um^2.
  double cell_adhesion = 0;       // cell-cell
  double substrate_adhesion = 0;  // cell-substrate (the agar surface z = 0)
  double adhesion_range = 0.1;    // um
  // vertical2d: only cells whose centre is below this height (um) take nutrient from the agar
  // (infinity: every cell, whatever its height).
  double uptake_height = HUGE_VAL;
  // vertical2d: the cells that touch the agar (lowest point within adhesion_range of it) eat,
  // from the surface beneath that point; false: the column rule above (uptake_height).
  bool contact_uptake = false;
  // vertical2d: friction of a cell not touching the agar, as a fraction of zeta (1: all feel zeta).
  double free_drag = 1.0;
  // vertical2d: the agar reaches at least this far past the colony's edges and this deep, um.
  double agar_margin = 0.0;
  // Below this sine of the angle between two rods the contact point blends from the clamped
  // closest points towards the midpoint of their overlapping interval (engine/mechanics/geometry.hpp). It
  // sets the tilt stiffness of near-parallel loaded pairs, ~ F (a_i + a_j) / sine: 0.1 since
  // 2026-12-13 (0.01 before), docs/MODEL_NOTES.md.
  double parallel_blend_sine = 0.1;

  double monod(double c) const { return c / (c_half + c); }
  double l_max() const { return aspect_ratio * diameter; }
  double beta() const { return k * rho0 / (phi * c0); }
};

struct Numerics {
  IntegratorKind integrator = IntegratorKind::AdaptiveEuler;
  double dt = 1e-5;               // h, fixed step (explicit_euler); initial step (adaptive)
  double dt_max = 1e-3;           // h, adaptive upper bound
  double max_displacement = 0.05; // um, adaptive: largest tip displacement per step
  double stability_safety = 1.2;  // adaptive: dt <= safety * 2 / lambda_est (see Simulation::choose_dt)
  double skin = 0.3;              // um, neighbour-list skin
  double grid_spacing = 1;        // um, nutrient grid
  double nutrient_dt = 2e-4;      // h, interval between implicit diffusion solves
  // strip2d: the nutrient is the steady state in the front's frame (NutrientField::solve_steady),
  // solved every nutrient_dt, instead of being time-stepped.
  bool quasi_static_nutrient = false;
  double growth_dt = 5e-5;        // h, interval between growth (uptake, growth, division) updates
  double nutrient_ahead = 25;     // um, Dirichlet c = c0 boundary kept this far ahead of the front
  double freeze_depth = 80;       // um, strip2d: cells this far behind the front are frozen
  double max_overlap = 0.9;       // h/d above which the run is declared unstable
  // Freezing of cells that no longer grow or move (checked every nutrient_dt): a mobile cell
  // with f(c)/f(c0) < freeze_growth whose tips moved less than freeze_speed x nutrient_dt since
  // the last check becomes an immobile obstacle; it wakes when any listed contact's overlap
  // exceeds its overlap at freezing by wake_overlap (h/d).
  bool freeze = true;
  double freeze_growth = 1e-3;
  double freeze_speed = 5;        // um/h
  double wake_overlap = 0.05;
  // radial2d: frozen cells far from every mobile one leave the step for a compact archive
  // (engine/agents2d/frozen_archive.hpp); the same step, up to the order of sums.
  bool frozen_archive = true;
  // 1D scenes: the domain [0, domain_length] (um); c = c0 at its far end. The run stops cleanly
  // ("reached the domain bound") when the front comes within domain_margin of that end.
  double domain_length = 2000;
  double domain_margin = 50;
  double initial_length = 20;     // 1D scenes: colony length at t = 0, um
  double newton_tolerance = 1e-10; // implicit solves: relative size of the last Newton update
  // rkc2, rkc1, ros2: the step is chosen so that the estimated local error, RMS over mobile cells
  // of |error of the centre| + (half-length) x |error of the angle|, stays below `tolerance` (um).
  double tolerance = 0.03;
  int max_stages = 400;           // rkc2, rkc1: a step needing more stages is shortened
  // rkc2, rkc1: the damping eps of the stability polynomial (w0 = 1 + eps / s^2; engine/mechanics/stiff.hpp;
  // the run spec's default is 0.5 for rkc2, kRkc1Damping for rkc1).
  double rkc_damping = 0.5;
  double cg_tolerance = 1e-3;     // ros2: relative residual of the linear solves
  int cg_max_iterations = 300;    // ros2: a solve needing more fails the attempt (step shortened)
};

// The conditions the user asked for; the first one reached ends the run successfully. An
// unset one never fires (time: infinity, cells: the largest count).
struct StopCondition {
  double time = 1;                       // h; std::numeric_limits<double>::infinity(): none
  std::int64_t cells = 100000;           // stop when the colony reaches this many cells
  std::optional<double> front_distance;  // um moved by the mean front
  std::optional<double> wall_seconds;    // wall-clock budget
  bool has_time() const { return std::isfinite(time); }
  bool has_cells() const { return cells < std::numeric_limits<std::int64_t>::max(); }
};

// Safety bounds of whoever runs the spec (the CLI's defaults, colonyd's --max-* options), not
// the user's stop: a run that reaches one stops cleanly with status LimitReached, saying which
// and where it was set (`origin`), partial result kept. The amounts a spec fixes in advance (grid
// points, sample counts, a named cell count) are checked against these before anything runs.
struct RunLimits {
  std::int64_t cells = 10'000'000;            // colony size (memory: ~1 KiB per cell)
  std::optional<double> wall_seconds;         // wall clock of one run
  std::optional<std::int64_t> result_bytes;   // size of the result file, checked after each write
  std::int64_t snapshots = 10'000;            // snapshots written
  std::int64_t metrics_samples = 1'000'000;   // metrics samples written
  std::int64_t grid_points = 100'000'000;     // 2D nutrient grid points (~18 B each; spec check)
  std::int64_t grid_nodes_1d = 10'000'000;    // 1D grid nodes (~40 B each; spec check)
  std::string origin = "colony run's default limits";  // says where a limit came from
};

struct OutputSchedule {
  double metrics_interval = 0.01;   // h
  double snapshot_interval = 0.1;   // h
  bool nutrient_snapshots = true;
  std::string author;               // H5MD author name ("" : unknown)
  double checkpoint_interval = 60;  // wall s between checkpoints (0: every step)
};

struct RunConfig {
  SceneKind scene = SceneKind::Strip2D;
  std::uint64_t seed = 1;
  PhysicsParams physics;
  Numerics numerics;
  StopCondition stop;
  RunLimits limits;
  OutputSchedule output;
  // Opaque to the engine: copied into /parameters of the result file.
  std::string spec_json;
  std::string resolved_spec_json;
};

const char* scene_name(SceneKind s);
const char* integrator_name(IntegratorKind k);

}  // namespace colony
