#include "api/run_spec.hpp"

#include "api/json_input.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <type_traits>

namespace colony::api {

using nlohmann::json;

namespace {

const std::vector<std::string> kScenes = {"strip2d", "radial2d", "vertical2d", "agents1d",
                                          "continuum1d-incompressible", "continuum1d-compressible"};
// Which scenes a field applies to.
const std::vector<std::string> kAgents2D = {"strip2d", "radial2d", "vertical2d"};
const std::vector<std::string> kAgents = {"strip2d", "radial2d", "vertical2d", "agents1d"};
const std::vector<std::string> kMechanics = {"strip2d", "radial2d", "vertical2d", "agents1d", "continuum1d-compressible"};
const std::vector<std::string> kOneD = {"agents1d", "continuum1d-incompressible", "continuum1d-compressible"};

bool is_one_d(const std::string& scene) { return std::find(kOneD.begin(), kOneD.end(), scene) != kOneD.end(); }
const std::vector<std::string> kSections = {"params", "numerics", "stop", "output"};
const std::vector<std::string> kStopFields = {"time", "cells", "front_distance", "wall_seconds"};
// Shortest sample interval (h, 3.6 ms of colony time): below it sample times stop being distinct
// doubles over a long run, and no scene steps that finely.
constexpr double kMinInterval = 1e-6;
constexpr double kRho0 = 1.0;  // close-packed biomass per unit area (2D)

double num(const json& r, const char* section, const char* name) {
  return r.at(section).at(name).get<double>();
}

// Front speed estimate from the paper's scaling argument (Eq. 9) with mu rho0 = zeta / d:
// v ~ sqrt(E phi f(c0) d / zeta) (1 - beta)^(3/4), floored for beta >= 1. Used only to size
// the nutrient window and the frozen region; the resolved spec records it.
// How fast the nutrient relaxes against how fast the colony grows: it relaxes across the
// depletion layer (the penetration depth lambda = sqrt(D / (k rho0))) in lambda^2 / D = 1 / (k rho0),
// the colony grows in 1 / (phi f(c0)): their ratio is f(c0) / beta (c0 = 1).
double relaxation_ratio(const json& r) {
  const double c0 = num(r, "params", "c0"), ch = num(r, "params", "c_half");
  return (c0 / (ch + c0)) * num(r, "params", "phi") / (num(r, "params", "k") * kRho0);
}
constexpr double kQuasiStaticRatio = 0.1;

double speed_estimate(const json& r) {
  const double E = num(r, "params", "E"), zeta = num(r, "params", "zeta");
  const double phi = num(r, "params", "phi"), c0 = num(r, "params", "c0");
  const double ch = num(r, "params", "c_half"), beta = num(r, "params", "beta");
  const double f0 = c0 / (ch + c0);
  return std::sqrt(E * phi * f0 / zeta) * std::pow(std::max(1.0 - beta, 0.05), 0.75);
}

bool stiff_integrator(const json& r) {
  const std::string integ = r["numerics"].value("integrator", "");
  return integ == "rkc2" || integ == "rkc1" || integ == "ros2";
}

// The default numerics.tolerance (rkc2, rkc1): the loose one wherever it was measured to hold.
// rkc1 is also the default integrator where its loose tolerance holds (docs/NUMERICS.md, "rkc1").
constexpr double kLooseTolerance = 0.1, kTightTolerance = 0.03, kLooseToleranceBetaMax = 0.9, kRkc1BetaMax = 0.5;
bool front_scene(const json& r) {
  const std::string sc = r.at("scene");
  return sc == "strip2d" || sc == "radial2d";
}
// The default integrator of strip2d and radial2d for the spec's front.
std::string front_default_integrator(const json& r) { return num(r, "params", "beta") <= kRkc1BetaMax ? "rkc1" : "rkc2"; }
bool loose_tolerance_holds(const json& r) {
  const std::string integ = r["numerics"].value("integrator", "");
  const double beta = num(r, "params", "beta");
  return front_scene(r) && ((integ == "rkc2" && beta <= kLooseToleranceBetaMax) || (integ == "rkc1" && beta <= kRkc1BetaMax));
}

FieldDef number(std::string section, std::string name, std::string unit, std::string desc,
                std::optional<double> lo, bool lo_excl, std::optional<double> hi, json def) {
  FieldDef f;
  f.section = std::move(section); f.name = std::move(name); f.unit = std::move(unit);
  f.description = std::move(desc); f.minimum = lo; f.exclusive_minimum = lo_excl; f.maximum = hi;
  f.fixed_default = std::move(def);
  return f;
}

// A true/false field (def: its default; json() for one derived() gives).
FieldDef boolean(std::string section, std::string name, std::string desc, json def) {
  FieldDef f;
  f.section = std::move(section); f.name = std::move(name); f.type = FieldType::Boolean;
  f.description = std::move(desc);
  f.fixed_default = std::move(def);
  return f;
}

// A string field that takes one of `choices`.
FieldDef choice(std::string section, std::string name, std::vector<std::string> choices, std::string desc) {
  FieldDef f;
  f.section = std::move(section); f.name = std::move(name); f.type = FieldType::String;
  f.choices = std::move(choices);
  f.description = std::move(desc);
  return f;
}

FieldDef derived(FieldDef f, std::string rule, std::function<json(const json&)> fn) {
  f.default_rule = std::move(rule);
  f.derived_default = std::move(fn);
  return f;
}

FieldDef only(FieldDef f, std::vector<std::string> scenes) {
  f.scenes = std::move(scenes);
  return f;
}

std::vector<FieldDef> make_fields() {
  std::vector<FieldDef> v;
  {
    FieldDef f;
    f.name = "scene"; f.type = FieldType::String; f.choices = kScenes;
    f.description = "Which model to run: strip2d (a periodic strip grown from a line of cells, "
                    "co-moving window), radial2d (a colony grown from one cell), vertical2d (cells in "
                    "the vertical plane over the agar, with adhesion), agents1d (rods on a line), "
                    "continuum1d-incompressible (paper Eqs. 1-2), continuum1d-compressible (Eqs. 6-8).";
    f.fixed_default = "strip2d";
    v.push_back(f);
  }
  {
    FieldDef f = number("", "seed", "", "Seed of the counter-based random numbers (division "
                        "lengths and angles, initial state). Same spec and seed, same result.",
                        0.0, false, 9007199254740991.0, 1);
    f.type = FieldType::Integer;
    v.push_back(f);
  }
  // params: the physics (MODEL.md sections 2, 3, 6).
  v.push_back(only(number("params", "E", "Pa", "Hertz modulus: contact force E d^(1/2) h^(3/2); continuum1d-compressible: p = E (1 - rho0/rho)^(3/2).", 0.0, true, 1e10, 4e6), kMechanics));
  v.push_back(only(number("params", "zeta", "Pa h", "Friction with the surface per unit cell length (continuum: mu rho0 = zeta / d).", 0.0, true, 1e8, 200), kMechanics));
  v.push_back(number("params", "phi", "1/h", "Maximal growth rate: dm/dt = phi f(c) m.", 0.0, true, 1e4, 10));
  {
    FieldDef k = number("params", "k", "c/h", "Nutrient uptake per unit biomass density: dc/dt = -k f(c) rho. "
                        "Give k or beta, not both; the resolved spec has both.", 0.0, true, 1e6, json());
    k.optional_pair = true;
    v.push_back(k);
    FieldDef b = number("params", "beta", "", "Branching parameter beta = k rho0 / (phi c0), rho0 = 1. "
                        "Give k or beta, not both (default beta = 0.5).", 0.0, true, 100.0, json());
    b.optional_pair = true;
    v.push_back(b);
  }
  v.push_back(number("params", "D", "um^2/h", "Nutrient diffusion constant.", 0.0, true, 1e9, 100));
  v.push_back(number("params", "c0", "c", "Nutrient concentration far ahead of the front.", 0.0, true, 1e6, 1));
  v.push_back(derived(number("params", "c_half", "c", "Monod half-saturation: f(c) = c / (c_half + c).", 0.0, true, 1e6, json()),
                      "0.1 c0", [](const json& r) { return 0.1 * num(r, "params", "c0"); }));
  v.push_back(only(number("params", "aspect_ratio", "", "Division length over diameter, l_max / d (4: E. coli-like, 2: yeast-like).", 1.2, false, 20.0, 4), kAgents));
  v.push_back(only(number("params", "division_noise", "", "sigma_div: each cell divides at l_max (1 + sigma xi), xi ~ U[-1, 1].", 0.0, false, 0.5, 0.1), kAgents));
  v.push_back(only(number("params", "division_angle_noise", "rad", "eps: each daughter's axis is turned by U[-eps, eps].", 0.0, false, 1.5707963, 0.001 * std::numbers::pi), kAgents2D));
  {
    FieldDef w = number("params", "width", "um", "Width of the periodic strip.", 20.0, false, 1e5, 100);
    w.scenes = {"strip2d"};
    v.push_back(w);
  }
  v.push_back(only(number("params", "parallel_blend_sine", "", "Contact model: below this sine of the angle between two rods the contact point blends from the clamped closest points "
                          "towards the midpoint of their overlapping interval (continuous torque through parallel); a rod on strip2d's wall or vertical2d's agar blends its lowest point "
                          "the same way. It sets the tilt stiffness of a loaded near-parallel contact, ~ F (a_i + a_j) / sine: at 0.1 that is 1-8x the stiffness of the same force "
                          "spread along the overlap (h = 0.05-0.3 d), at 0.01 (the default until 2026-12-13) 13-80x, the stiffest mode of a dense packing. Front speed and biomass "
                          "rate do not depend on it; roughness does: strip2d W = 60 um, beta 0.5, 3.21 um^2 at 0.01, 2.83 at 0.1, 2.36 at 0.3 (~12% below the sharp limit at "
                          "the default). For roughness amplitudes use 0.03 or less, at 1.2x the wall time on a W = 60 um strip "
                          "and 1.5x on a W = 500 um one (docs/NUMERICS.md).", 0.0, true, 0.5, 0.1), kAgents2D));
  const std::vector<std::string> vert = {"vertical2d"};
  v.push_back(only(number("params", "cell_adhesion", "Pa um^2", "vertical2d: constant attraction between two cells whose surfaces are closer than adhesion_range (or overlap).", 0.0, false, 1e8, 500), vert));
  v.push_back(only(number("params", "substrate_adhesion", "Pa um^2", "vertical2d: constant pull of a cell's lowest point onto the agar surface within adhesion_range of it.", 0.0, false, 1e8, 2000), vert));
  v.push_back(only(number("params", "adhesion_range", "um", "vertical2d: reach of both adhesions beyond contact.", 0.0, true, 1.0, 0.1), vert));
  {
    FieldDef f = choice("params", "uptake", {"contact", "column"},
                        "vertical2d: which cells take nutrient from the agar. contact: a cell whose lowest point is within adhesion_range of "
                        "the agar surface (it touches the agar), from the surface beneath that point; the rest of the colony lives on what "
                        "it is pushed (the paper's picture). column: every cell whose centre is below uptake_height, from the surface "
                        "beneath its centre (the model before 2026-12-18, docs/MODEL_NOTES.md).");
    f.fixed_default = "contact";
    f.scenes = vert;
    v.push_back(f);
  }
  {
    FieldDef f = only(number("params", "uptake_height", "um", "vertical2d, uptake = column: only cells whose centre is below this height take nutrient from the agar "
                             "(null: every cell, whatever its height, takes from the agar beneath it).", 0.0, true, 1e6, json()), vert);
    f.nullable = true;
    v.push_back(f);
  }
  v.push_back(only(number("params", "free_drag", "", "vertical2d: the friction of a cell that does not touch the agar (lowest point more than "
                          "adhesion_range above it), as a fraction of zeta; cells touching the agar feel zeta. 1: substrate friction for every cell "
                          "(the model before 2026-12-18). Our choice, docs/MODEL_NOTES.md.", 0.0, true, 1.0, 0.1), vert));
  v.push_back(only(number("params", "agar_margin", "um", "vertical2d: the agar reaches at least this far past the colony's edges and this deep "
                          "below the surface; c = c0 on its far faces stands in for an unbounded agar (a half-plane).", 1.0, false, 1e4, 150.0), vert));
  // numerics
  {
    FieldDef f;
    f.section = "numerics"; f.name = "integrator"; f.type = FieldType::String;
    f.choices = {"explicit_euler", "adaptive_euler", "implicit_euler", "rkc2", "rkc1", "ros2"};
    f.scene_choices = [](const std::string& sc) {
      return sc == "agents1d" ? std::vector<std::string>{"explicit_euler", "implicit_euler"}
                              : std::vector<std::string>{"explicit_euler", "adaptive_euler", "rkc2", "rkc1", "ros2"};
    };
    f.description = "explicit_euler: fixed dt (the reference method of the field). adaptive_euler (2D agent scenes): "
                    "explicit Euler with dt bounded by max_displacement and by stability_safety x 2 / lambda_max. "
                    "implicit_euler (agents1d): backward Euler, Newton on the chain's tridiagonal Jacobian. "
                    "rkc2 (2D agent scenes): second-order Runge-Kutta-Chebyshev, as many stages as the contact stiffness "
                    "needs for the step, dt set by numerics.tolerance. rkc1 (2D agent scenes): first-order (damped "
                    "Chebyshev) Runge-Kutta-Chebyshev, 2.9x rkc2's stability interval per stage, dt set by "
                    "numerics.tolerance. ros2 (2D agent scenes): second-order L-stable "
                    "Rosenbrock-W with the Gauss-Newton contact Hessian, conjugate gradients, dt set by numerics.tolerance "
                    "(docs/NUMERICS.md).";
    f.default_rule = "implicit_euler for agents1d; for strip2d and radial2d rkc1 when params.beta <= 0.5, rkc2 otherwise "
                     "(measured: derived.integrator_reason, docs/NUMERICS.md); adaptive_euler for vertical2d";
    f.derived_default = [](const json& r) {
      const std::string sc = r.at("scene");
      if (sc == "agents1d") return json("implicit_euler");
      if (sc == "vertical2d") return json("adaptive_euler");
      return json(front_default_integrator(r));
    };
    f.scenes = kAgents;
    v.push_back(f);
  }
  v.push_back(derived(number("numerics", "dt", "h", "Time step of explicit_euler and implicit_euler (first step of adaptive_euler, rkc2, rkc1 and ros2); the continuum scenes' step.", 0.0, true, 1.0, json()),
                      "0.01 zeta / E (BiofilmDES's step) for explicit and adaptive Euler; 0.001 / phi for implicit_euler and "
                      "continuum1d-compressible; 0.0002 / phi for continuum1d-incompressible (its front speed is first order in dt: "
                      "-0.22% at 0.001 / phi, -0.05% at 0.0002 / phi against the travelling wave, docs/VALIDATION.md P1)",
                      [](const json& r) {
                        const std::string sc = r.at("scene");
                        if (sc == "continuum1d-incompressible") return 0.0002 / num(r, "params", "phi");
                        const bool implicit = sc.rfind("continuum1d", 0) == 0 || r["numerics"].value("integrator", "") == "implicit_euler";
                        return implicit ? 0.001 / num(r, "params", "phi") : 0.01 * num(r, "params", "zeta") / num(r, "params", "E");
                      }));
  v.push_back(only(derived(number("numerics", "tolerance", "um", "rkc2, rkc1, ros2: local error per step, RMS over the mobile cells of the centre's error plus half-length x the angle's error. The default is the loosest measured to keep the front speed within 1% and the roughness and biomass rate within their seed-to-seed error, for the front the spec's beta gives (derived.tolerance_reason; docs/NUMERICS.md).", 0.0, true, 1.0, json()),
                           "0.1 for rkc1 in strip2d and radial2d when params.beta <= 0.5 (its default there: front speed +0.3% against rkc2 at 0.03, roughness within its error bar); 0.1 for rkc2 in strip2d and radial2d when params.beta <= 0.9 (smooth fronts: strip2d front speed -0.2% at beta = 0.5 and +0.6% at beta = 0.9 against tighter tolerances, roughness within its error bar); 0.03 otherwise (at beta = 2 tolerance 0.1 lost 27% of the roughness and 5% of the biomass rate, 0.05 3.8% of the biomass rate)",
                           [](const json& r) { return json(loose_tolerance_holds(r) ? kLooseTolerance : kTightTolerance); }),
                   kAgents2D));
  {
    FieldDef f = only(number("numerics", "max_stages", "", "rkc2, rkc1: most stages per step (a step needing more is shortened).", 2.0, false, 10000.0, 400), kAgents2D);
    f.type = FieldType::Integer;
    v.push_back(f);
  }
  v.push_back(only(derived(number("numerics", "rkc_damping", "", "rkc2, rkc1: damping eps of the Chebyshev stability polynomial (w0 = 1 + eps / s^2). Larger damps stiff modes harder per step (rkc2: the amplification away from z = 0 is at most 0.95 at Sommeijer's 2/13, 0.86 at 0.5, 0.75 at 1) for a slightly shorter stability interval per stage (rkc2: 0.650, 0.623, 0.589 s^2; rkc1: ~(2 - 4 eps / 3) s^2 for small eps, 1.82 s^2 at 0.15). rkc2's default is the one measured fastest on strip2d W = 500 um with the front speed within its seed-to-seed error; rkc1's damps the stiff modes as hard (0.86 at s = 15) (docs/NUMERICS.md).", 0.0, true, 4.0, json()),
                           "0.5 for rkc2, 0.15 for rkc1", [](const json& r) {
                             return json(r["numerics"].value("integrator", "") == "rkc1" ? kRkc1Damping : 0.5);
                           }), kAgents2D));
  v.push_back(only(number("numerics", "cg_tolerance", "", "ros2: relative residual at which the conjugate-gradient solves stop.", 0.0, true, 0.1, 1e-3), kAgents2D));
  {
    FieldDef f = only(number("numerics", "cg_max_iterations", "", "ros2: a linear solve needing more iterations fails the attempt (the step is shortened).", 1.0, false, 100000.0, 300), kAgents2D);
    f.type = FieldType::Integer;
    v.push_back(f);
  }
  v.push_back(only(derived(number("numerics", "dt_max", "h", "adaptive_euler, rkc2, rkc1, ros2: largest step.", 0.0, true, 1.0, json()),
                           "0.02 / phi for rkc2, rkc1 and ros2, 0.002 / phi for adaptive_euler", [](const json& r) {
                             return (stiff_integrator(r) ? 0.02 : 0.002) / num(r, "params", "phi");
                           }), kAgents2D));
  v.push_back(only(number("numerics", "max_displacement", "um", "adaptive_euler: largest distance any cell tip moves in one step.", 0.0, true, 1.0, 0.05), kAgents2D));
  v.push_back(only(number("numerics", "stability_safety", "", "adaptive_euler: dt <= safety x 2 / lambda_est, lambda_est = 4 sum(dF/dh) / (zeta l) over each cell's contacts (explicit Euler blew up between 2x and 4x the safety-1 step in radial2d at 2e4 cells: docs/MODEL_NOTES.md).", 0.0, true, 4.0, 1.2), kAgents2D));
  v.push_back(only(derived(number("numerics", "skin", "um", "Neighbour-list skin: the list is rebuilt when a cell drifts past skin / 2 (rkc2, rkc1 and ros2 also redo a step whose stages drift past it).", 0.0, true, 5.0, json()),
                           "2.4 for rkc1 in radial2d (to 1e6 cells: 991 list builds against 4,219 at 1.6, 576 s against 749 s, peak 941 against 742 MiB; to 2e5 cells 2.4 beat 1.6 and 3.2), 1.6 for rkc1 elsewhere (strip2d W = 500 um to steady state: 145 s against 163 s at 2.4 and 164 s at 2.0: its list builds are cheap) and for rkc2 (radial2d to 1e6 cells: 1,363 list builds and 645 retried steps against 5,892 and 1,830 at 1.0, 16 min 7 s against 21 min 1 s, 745 against 661 MiB; on a W = 500 um strip 1.6 beat 0.8, 1.0, 1.3 and 2.0), 1.0 for ros2 (its steps are ~30x longer than the explicit ones), 0.3 otherwise",
                           [](const json& r) {
                             const std::string integ = r["numerics"].value("integrator", "");
                             if (integ == "rkc1" && r.at("scene") == "radial2d") return 2.4;
                             return integ == "rkc2" || integ == "rkc1" ? 1.6 : integ == "ros2" ? 1.0 : 0.3;
                           }), kAgents2D));
  v.push_back(number("numerics", "grid_spacing", "um", "Nutrient grid spacing.", 0.1, false, 50.0, 1.0));
  v.push_back(only(derived(number("numerics", "growth_dt", "h", "Interval between growth updates (uptake, growth, division) over the mechanics steps taken meanwhile: "
                             "growth needs phi dt << 1, the contact mechanics far smaller steps.", 0.0, true, 1.0, json()),
                      "0.0005 / phi", [](const json& r) { return 0.0005 / num(r, "params", "phi"); }), kAgents2D));
  v.push_back(only(derived(number("numerics", "nutrient_dt", "h", "Interval between nutrient solves, implicit diffusion or quasi-static (uptake is taken every growth step).", 0.0, true, 1.0, json()),
                      "0.002 / phi", [](const json& r) { return 0.002 / num(r, "params", "phi"); }), kAgents2D));
  {
    FieldDef f = choice("numerics", "nutrient_model", {"time_stepped", "quasi_static"}, "");
    f.description = "strip2d: time_stepped solves dc/dt = D lap c - k f(c) rho implicitly every nutrient_dt; quasi_static "
                    "replaces c every nutrient_dt by the steady state in the frame of the front (moving at its measured speed), "
                    "Newton-Krylov. Quasi-static holds when the field relaxes much faster than the colony grows, both across "
                    "the depletion layer (derived.nutrient_relaxation_ratio = f(c0) / beta) and over the nutrient_ahead gap to "
                    "the c0 boundary (derived.nutrient_supply_ratio = phi f(c0) nutrient_ahead^2 / D): both < 0.1. Where it "
                    "holds it agrees with time_stepped (biomass rate within 0.2% at beta = 10, D = 1e4), but costs 8x more: the "
                    "implicit time step is O(cells of the grid) and unconditionally stable (docs/NUMERICS.md).";
    f.default_rule = "time_stepped: the cheaper of the two wherever both hold (measured; derived.nutrient_model_reason)";
    f.derived_default = [](const json&) { return json("time_stepped"); };
    f.scenes = {"strip2d"};
    v.push_back(f);
  }
  v.push_back(only(derived(number("numerics", "nutrient_ahead", "um", "Distance from the front's leading point to the c = c0 boundary.", 1.0, false, 1e5, json()),
                      "clamp(5 D / v_est, 10 um, 200 um), v_est the speed estimate in derived: ahead of the front c "
                      "relaxes to c0 over D / v",
                      [](const json& r) {
                        return std::clamp(5 * num(r, "params", "D") / speed_estimate(r), 10.0, 200.0);
                      }), kAgents2D));
  {
    FieldDef f = derived(number("numerics", "freeze_depth", "um", "strip2d: cells whose top is this far behind the mean front are frozen (immobile obstacles, no growth).", 10.0, false, 1e6, json()),
                         "clamp(4 v_est / (phi f(c0)), 40 um, 400 um)",
                         [](const json& r) {
                           const double phi = num(r, "params", "phi"), c0 = num(r, "params", "c0");
                           const double f0 = c0 / (num(r, "params", "c_half") + c0);
                           return std::clamp(4 * speed_estimate(r) / (phi * f0), 40.0, 400.0);
                         });
    f.scenes = {"strip2d"};
    v.push_back(f);
  }
  v.push_back(only(number("numerics", "max_overlap", "", "Overlap h/d above which the run stops as unstable (agents1d: h / ((l_i + l_j) / 2), since a squeezed chain overlaps by more than d).", 0.0, true, 2.0, 0.9), kAgents));
  v.push_back(only(derived(boolean("numerics", "freeze",
                                    "Freeze cells that no longer grow or move: they stay as immobile obstacles, are not "
                                    "integrated, and wake when pushed harder (freeze_growth, freeze_speed, wake_overlap). "
                                    "agents1d: the starved, still cells behind the active layer form a frozen prefix of the chain "
                                    "(off by default there: the chain solve is O(N) anyway, and the frozen prefix acts as a rigid "
                                    "wall, moving the front by ~1-2% in 2 h: docs/MODEL_NOTES.md).",
                                    json()),
                            "false for agents1d, true otherwise", [](const json& r) { return json(r.at("scene") != "agents1d"); }),
                    kAgents));
  v.push_back(only(number("numerics", "freeze_growth", "", "A cell counts as starved when f(c) / f(c0) is below this.", 0.0, false, 1.0, 1e-3), kAgents));
  v.push_back(only(derived(number("numerics", "freeze_speed", "um/h", "A starved cell is frozen when its tips moved slower than this over the last nutrient_dt (agents1d: the last step).", 0.0, false, 1e9, json()),
                      "0.02 v_est", [](const json& r) { return 0.02 * speed_estimate(r); }), kAgents));
  v.push_back(only(boolean("numerics", "frozen_archive",
                           "Keep the frozen interior out of the step: frozen cells with no mobile cell within two tiles "
                           "(a tile is 1.25 x (l_max (1 + division_noise) + skin)) go to a compact archive (72 bytes a cell: no "
                           "neighbour list, forces or per-step arrays) that snapshots, measurements and checkpoints still "
                           "read, and come back when a mobile cell comes within one tile. The mechanics are the same, up "
                           "to the order in which sums are taken (docs/ARCHITECTURE.md).",
                           true),
                   {"radial2d"}));
  v.push_back(only(number("numerics", "wake_overlap", "", "A frozen cell wakes when a contact's overlap h/d exceeds its overlap at freezing by this.", 0.0, true, 1.0, 0.05), kAgents2D));
  v.push_back(only(number("numerics", "domain_length", "um", "1D scenes: the domain [0, L]; c = c0 beyond x = L.", 10.0, false, 1e7, 2000), kOneD));
  v.push_back(only(number("numerics", "domain_margin", "um", "1D scenes: the run stops (successful, saying so) when the front comes this close to x = L.", 0.0, true, 1e6, 50), kOneD));
  v.push_back(only(number("numerics", "initial_length", "um", "1D scenes: length of the packed colony at t = 0, grown from x = 0.", 0.0, true, 1e6, 20), kOneD));
  v.push_back(only(number("numerics", "newton_tolerance", "", "Implicit solves: Newton stops when every residual is below this (relative to d or rho0).", 0.0, true, 1e-3, 1e-10),
                   std::vector<std::string>{"agents1d", "continuum1d-compressible"}));
  // stop
  // The stop conditions the spec names are the ones that end the run (the first reached); the
  // defaults apply only to a spec that names none (resolve_spec). Safety limits stay on top.
  {
    FieldDef f = number("stop", "time", "h", "Stop at this simulated time (null: no limit).", 0.0, true, 1e6, 1.0);
    f.nullable = true;
    f.default_rule = "1 when the spec names no stop condition, otherwise null";
    v.push_back(f);
  }
  {
    FieldDef f = number("stop", "cells", "", "Stop when the colony has this many cells (null: no limit; the runner's "
                        "cell limit, colony run or colonyd --max-cells, still applies).", 1.0, false, 1e9, 100000);
    f.type = FieldType::Integer;
    f.nullable = true;
    f.default_rule = "100000 when the spec names no stop condition, otherwise null";
    f.scenes = kAgents;
    v.push_back(f);
  }
  {
    FieldDef f = number("stop", "front_distance", "um", "Stop when the mean front has moved this far (null: no limit).", 0.0, true, 1e9, json());
    f.nullable = true;
    v.push_back(f);
    FieldDef w = number("stop", "wall_seconds", "s", "Wall-clock budget (null: no limit).", 0.0, true, 1e9, json());
    w.nullable = true;
    v.push_back(w);
  }
  // output
  v.push_back(number("output", "metrics_interval", "h", "Simulated time between metrics samples (observables, progress events); at most one "
                     "per step. stop.time / metrics_interval may not exceed the runner's limit (1e6 samples).", kMinInterval, false, 1e6, 0.01));
  v.push_back(number("output", "snapshot_interval", "h", "Simulated time between snapshots of the cells and the nutrient field; at most one per "
                     "step. stop.time / snapshot_interval may not exceed the runner's limit (1e4 snapshots).", kMinInterval, false, 1e6, 0.1));
  v.push_back(boolean("output", "nutrient_snapshots", "Write the nutrient field with each snapshot.", true));
  {
    FieldDef f;
    f.section = "output"; f.name = "author"; f.type = FieldType::String;
    f.max_length = 200;
    f.description = "The person responsible for the run, as the result file's H5MD author (printable ASCII, at most 200 "
                    "characters; empty: the file says \"unknown\").";
    f.fixed_default = "";
    v.push_back(f);
  }
  v.push_back(number("output", "checkpoint_interval", "s", "Wall-clock time between checkpoints, from which a stopped run "
                     "resumes exactly as if it had never stopped (0: after every step, for tests; a graceful stop takes one "
                     "too). Does not change the result: a run may resume with another interval.", 0.0, false, 1e6, 60));
  return v;
}

const char* type_name(const json& j) {
  switch (j.type()) {
    case json::value_t::null: return "null";
    case json::value_t::boolean: return "boolean";
    case json::value_t::string: return "string";
    case json::value_t::array: return "array";
    case json::value_t::object: return "object";
    case json::value_t::number_integer:
    case json::value_t::number_unsigned: return "integer";
    case json::value_t::number_float: return "number";
    default: return "value";
  }
}

std::string fmt_num(double x) {
  std::ostringstream s;
  s << x;
  return s.str();
}

bool applies(const FieldDef& f, const std::string& scene) {
  return f.scenes.empty() || std::find(f.scenes.begin(), f.scenes.end(), scene) != f.scenes.end();
}

std::vector<std::string> choices_for(const FieldDef& f, const std::string& scene) {
  return f.scene_choices ? f.scene_choices(scene) : f.choices;
}

// The checks a JSON Schema states too (type, enum, range): json_schema() says the same.
void check_value(const FieldDef& f, const json& v, const std::string& scene) {
  const std::string p = f.path();
  if (v.is_null()) {
    if (f.nullable) return;
    throw SpecError(p, "must not be null");
  }
  switch (f.type) {
    case FieldType::String: {
      if (!v.is_string()) throw SpecError(p, std::string("must be a string (got ") + type_name(v) + ")");
      const auto s = v.get<std::string>();
      if (f.choices.empty() && !f.scene_choices) {  // free text
        if (s.size() > f.max_length)
          throw SpecError(p, "must be at most " + std::to_string(f.max_length) + " characters (got " +
                                 std::to_string(s.size()) + ")");
        for (unsigned char ch : s)
          if (ch < 0x20 || ch > 0x7e) throw SpecError(p, "must be printable ASCII (letters, digits, spaces, punctuation)");
        return;
      }
      const auto choices = choices_for(f, scene);
      if (std::find(choices.begin(), choices.end(), s) == choices.end()) {
        std::string all;
        for (const auto& c : choices) all += (all.empty() ? "" : ", ") + c;
        throw SpecError(p, "must be one of " + all + (choices.size() < f.choices.size() ? " for " + scene : "") +
                               " (got \"" + s + "\")");
      }
      return;
    }
    case FieldType::Boolean:
      if (!v.is_boolean()) throw SpecError(p, std::string("must be true or false (got ") + type_name(v) + ")");
      return;
    case FieldType::Integer:
      // As in JSON Schema, a number with no fractional part (1.0, 1e3) is an integer.
      if (!v.is_number_integer() && !(v.is_number_float() && std::isfinite(v.get<double>()) &&
                                      v.get<double>() == std::floor(v.get<double>())))
        throw SpecError(p, std::string("must be an integer (got ") + type_name(v) + ")");
      break;
    case FieldType::Number:
      if (!v.is_number()) throw SpecError(p, std::string("must be a number (got ") + type_name(v) + ")");
      break;
  }
  const double x = v.get<double>();
  if (!std::isfinite(x)) throw SpecError(p, "must be finite");
  if (f.minimum) {
    if (f.exclusive_minimum ? !(x > *f.minimum) : !(x >= *f.minimum))
      throw SpecError(p, "must be " + std::string(f.exclusive_minimum ? "> " : ">= ") + fmt_num(*f.minimum) +
                             (f.unit.empty() ? "" : " " + f.unit) + " (got " + fmt_num(x) + ")");
  }
  if (f.maximum && x > *f.maximum)
    throw SpecError(p, "must be <= " + fmt_num(*f.maximum) + (f.unit.empty() ? "" : " " + f.unit) + " (got " + fmt_num(x) + ")");
}

IntegratorKind integrator_kind(const std::string& s) {
  if (s == "explicit_euler") return IntegratorKind::ExplicitEuler;
  if (s == "implicit_euler") return IntegratorKind::ImplicitEuler;
  if (s == "rkc2") return IntegratorKind::Rkc2;
  if (s == "rkc1") return IntegratorKind::Rkc1;
  if (s == "ros2") return IntegratorKind::Ros2;
  return IntegratorKind::AdaptiveEuler;
}

RunConfig to_config(const json& r) {
  RunConfig c;
  const std::string sc = r.at("scene");
  c.scene = sc == "radial2d"                     ? SceneKind::Radial2D
            : sc == "vertical2d"                 ? SceneKind::Vertical2D
            : sc == "agents1d"                   ? SceneKind::Agents1D
            : sc == "continuum1d-incompressible" ? SceneKind::Continuum1DIncompressible
            : sc == "continuum1d-compressible"   ? SceneKind::Continuum1DCompressible
                                                 : SceneKind::Strip2D;
  // Fields that do not apply to the scene are absent: the engine's defaults stay.
  auto get = [](const json& sec, const char* name, auto& dst) {
    if (sec.contains(name)) dst = sec.at(name).get<std::remove_reference_t<decltype(dst)>>();
  };
  c.seed = r.at("seed").get<std::uint64_t>();
  const json& p = r.at("params");
  PhysicsParams& ph = c.physics;
  get(p, "E", ph.E); get(p, "zeta", ph.zeta); get(p, "phi", ph.phi); get(p, "k", ph.k); get(p, "D", ph.D);
  get(p, "c0", ph.c0); get(p, "c_half", ph.c_half); get(p, "aspect_ratio", ph.aspect_ratio);
  get(p, "division_noise", ph.division_noise); get(p, "division_angle_noise", ph.division_angle_noise);
  get(p, "width", ph.width);
  get(p, "cell_adhesion", ph.cell_adhesion); get(p, "substrate_adhesion", ph.substrate_adhesion);
  get(p, "adhesion_range", ph.adhesion_range); get(p, "parallel_blend_sine", ph.parallel_blend_sine);
  if (p.contains("uptake_height") && !p.at("uptake_height").is_null()) ph.uptake_height = p.at("uptake_height").get<double>();
  if (p.contains("uptake")) ph.contact_uptake = p.at("uptake") == "contact";
  get(p, "free_drag", ph.free_drag); get(p, "agar_margin", ph.agar_margin);
  ph.rho0 = kRho0;
  const json& n = r.at("numerics");
  Numerics& nu = c.numerics;
  if (n.contains("integrator")) nu.integrator = integrator_kind(n.at("integrator"));
  get(n, "dt", nu.dt); get(n, "dt_max", nu.dt_max); get(n, "max_displacement", nu.max_displacement);
  get(n, "stability_safety", nu.stability_safety); get(n, "skin", nu.skin);
  get(n, "growth_dt", nu.growth_dt); get(n, "grid_spacing", nu.grid_spacing); get(n, "nutrient_dt", nu.nutrient_dt);
  if (n.contains("nutrient_model")) nu.quasi_static_nutrient = n.at("nutrient_model") == "quasi_static";
  get(n, "nutrient_ahead", nu.nutrient_ahead); get(n, "freeze_depth", nu.freeze_depth);
  get(n, "max_overlap", nu.max_overlap); get(n, "freeze", nu.freeze); get(n, "freeze_growth", nu.freeze_growth);
  get(n, "freeze_speed", nu.freeze_speed); get(n, "wake_overlap", nu.wake_overlap);
  get(n, "frozen_archive", nu.frozen_archive);
  get(n, "domain_length", nu.domain_length); get(n, "domain_margin", nu.domain_margin);
  get(n, "initial_length", nu.initial_length); get(n, "newton_tolerance", nu.newton_tolerance);
  get(n, "tolerance", nu.tolerance); get(n, "max_stages", nu.max_stages);
  get(n, "rkc_damping", nu.rkc_damping);
  get(n, "cg_tolerance", nu.cg_tolerance); get(n, "cg_max_iterations", nu.cg_max_iterations);
  const json& s = r.at("stop");
  c.stop.time = s.at("time").is_null() ? std::numeric_limits<double>::infinity() : s.at("time").get<double>();
  c.stop.cells = !s.contains("cells") || s.at("cells").is_null() ? std::numeric_limits<std::int64_t>::max()
                                                                 : s.at("cells").get<std::int64_t>();
  if (!s.at("front_distance").is_null()) c.stop.front_distance = s.at("front_distance").get<double>();
  if (!s.at("wall_seconds").is_null()) c.stop.wall_seconds = s.at("wall_seconds").get<double>();
  const json& o = r.at("output");
  c.output.metrics_interval = o.at("metrics_interval");
  c.output.snapshot_interval = o.at("snapshot_interval");
  c.output.nutrient_snapshots = o.at("nutrient_snapshots");
  c.output.author = o.at("author");
  c.output.checkpoint_interval = o.at("checkpoint_interval");
  return c;
}

// Checks that need several fields at once.
void check_cross_fields(const json& r) {
  const std::string scene = r.at("scene");
  const bool agents = r["params"].contains("aspect_ratio");
  const double lmax = agents ? num(r, "params", "aspect_ratio") * (1 + num(r, "params", "division_noise")) : 0.0;
  if (scene == "vertical2d" && r["params"].value("uptake", "contact") == "contact" && !r["params"]["uptake_height"].is_null())
    throw SpecError("params.uptake_height", "applies to uptake = \"column\" only (uptake is \"contact\": the cells touching the agar eat)",
                    "uptake-height-column");
  if (scene == "strip2d") {
    const double W = num(r, "params", "width");
    const double need = 2 * (lmax + num(r, "numerics", "skin"));
    if (W < need)
      throw SpecError("params.width", "must be at least 2 x (longest cell + skin) = " + fmt_num(need) + " um (got " + fmt_num(W) + ")", "strip-width");
    if (W / num(r, "numerics", "grid_spacing") < 3)
      throw SpecError("numerics.grid_spacing", "must give at least 3 grid cells across the strip (width / grid_spacing = " +
                                                    fmt_num(W / num(r, "numerics", "grid_spacing")) + ")", "strip-grid");
  }
  if (is_one_d(scene)) {
    const double L = num(r, "numerics", "domain_length"), h = num(r, "numerics", "grid_spacing");
    const double x0 = num(r, "numerics", "initial_length"), margin = num(r, "numerics", "domain_margin");
    if (L / h < 10)
      throw SpecError("numerics.grid_spacing", "must give at least 10 nodes over domain_length (got " + fmt_num(L / h) + ")", "domain-grid");
    if (x0 + margin >= L)
      throw SpecError("numerics.initial_length", "initial_length + domain_margin must be below domain_length = " + fmt_num(L) +
                                                     " um (got " + fmt_num(x0) + " + " + fmt_num(margin) + ")", "domain-fit");
    if (scene == "agents1d" && x0 < lmax)
      throw SpecError("numerics.initial_length", "must hold at least one cell: >= l_max (1 + division_noise) = " + fmt_num(lmax) +
                                                     " um (got " + fmt_num(x0) + ")", "domain-fit");
  }
}

// The largest colony a run can reach: its cell stop, or the runner's cell limit.
double max_cells(const json& r, const RunLimits& limits) {
  const json& c = r["stop"].contains("cells") ? r["stop"]["cells"] : json();
  return std::min<double>(c.is_null() ? static_cast<double>(limits.cells) : c.get<double>(), static_cast<double>(limits.cells));
}

// Upper estimate of the nutrient grid a run will hold at once (2D points, 1D nodes): what its
// memory grows with besides the cells. radial2d and vertical2d grow their box with the colony
// (to 1.25x what is needed), so their estimate is at the largest colony the run can reach.
double grid_points_estimate(const json& r, const RunLimits& limits) {
  const std::string sc = r.at("scene");
  const double h = num(r, "numerics", "grid_spacing");
  if (is_one_d(sc)) return num(r, "numerics", "domain_length") / h;
  const double ahead = num(r, "numerics", "nutrient_ahead");
  const double lmax = num(r, "params", "aspect_ratio") * (1 + num(r, "params", "division_noise"));
  if (sc == "strip2d")
    return std::ceil(num(r, "params", "width") / h) *
           (std::ceil((ahead + num(r, "numerics", "freeze_depth") + 5 * lmax) / h) + 4);
  // Mean cell area ~ 0.75 l_max d (d = 1 um), packed at ~0.7 on average over the colony.
  const double area = max_cells(r, limits) * 0.75 * lmax / 0.7;
  if (sc == "radial2d") {
    const double side = 2 * 1.25 * (std::sqrt(area / std::numbers::pi) + ahead + lmax);
    return std::pow(std::ceil(side / h), 2);
  }
  // vertical2d: the agar reaches agar_margin (or nutrient_ahead) past the edges and as deep;
  // it grows on both sides and below, so its depth follows its half width.
  const double margin = std::max(ahead, num(r, "params", "agar_margin"));
  const double half_width = 1.25 * (std::sqrt(2 * area / std::numbers::pi) + margin + lmax);
  return std::ceil(2 * half_width / h) * std::ceil(half_width / h);
}

// What a spec fixes in advance, against the runner's limits: refused before anything runs.
void check_resources(const json& r, const RunLimits& limits) {
  const json& stop = r.at("stop");
  const std::string from = " (" + limits.origin + ")";
  if (stop.contains("cells") && !stop["cells"].is_null() && stop["cells"].get<double>() > static_cast<double>(limits.cells))
    throw SpecError("stop.cells", "exceeds the limit of " + std::to_string(limits.cells) + " cells" + from, "limit-cells");
  if (limits.wall_seconds && !stop["wall_seconds"].is_null() && stop["wall_seconds"].get<double>() > *limits.wall_seconds)
    throw SpecError("stop.wall_seconds", "exceeds the limit of " + fmt_num(*limits.wall_seconds) + " s of wall time" + from, "limit-wall");
  const double grid = grid_points_estimate(r, limits);
  const std::int64_t grid_limit = is_one_d(r.at("scene")) ? limits.grid_nodes_1d : limits.grid_points;
  if (grid > static_cast<double>(grid_limit))
    throw SpecError("numerics.grid_spacing", "the nutrient grid would need about " + fmt_num(grid) + " points, more than the limit of " +
                                                 std::to_string(grid_limit) + from +
                                                 ": use a coarser grid_spacing, a smaller domain or a smaller colony", "limit-grid");
  if (!stop["time"].is_null()) {
    const double T = stop["time"].get<double>();
    // The run writes one at t = 0 and one at every multiple of the interval up to T.
    const double samples = std::floor(T / num(r, "output", "metrics_interval")) + 1;
    const double snaps = std::floor(T / num(r, "output", "snapshot_interval")) + 1;
    if (samples > static_cast<double>(limits.metrics_samples))
      throw SpecError("output.metrics_interval", "stop.time / metrics_interval = " + fmt_num(samples) + " samples, more than the limit of " +
                                                     std::to_string(limits.metrics_samples) + from, "limit-samples");
    if (snaps > static_cast<double>(limits.snapshots))
      throw SpecError("output.snapshot_interval", "stop.time / snapshot_interval = " + fmt_num(snaps) + " snapshots, more than the limit of " +
                                                      std::to_string(limits.snapshots) + from, "limit-snapshots");
  }
}

}  // namespace

const std::vector<FieldDef>& field_definitions() {
  static const std::vector<FieldDef> fields = make_fields();
  return fields;
}

const std::vector<std::string>& scene_names() { return kScenes; }

bool scene_runnable(const std::string& scene) {
  return std::find(kScenes.begin(), kScenes.end(), scene) != kScenes.end();
}

ResolvedSpec resolve_spec(const json& given, const std::optional<std::string>& scene_override,
                          const RunLimits& limits) {
  if (!given.is_object()) throw SpecError("", std::string("the run spec must be a JSON object (got ") + type_name(given) + ")");
  const auto& fields = field_definitions();
  if (given.contains("derived") && !given["derived"].is_object())
    throw SpecError("derived", std::string("must be an object (got ") + type_name(given["derived"]) + ")");

  // Unknown keys first, so a typo is reported as such rather than as a missing default.
  for (const auto& [key, val] : given.items()) {
    if (key == "derived") continue;  // output-only block of a resolved spec: recomputed
    const bool is_section = std::find(kSections.begin(), kSections.end(), key) != kSections.end();
    const bool is_top = std::any_of(fields.begin(), fields.end(), [&](const FieldDef& f) { return f.section.empty() && f.name == key; });
    if (!is_section && !is_top) throw SpecError(key, "unknown field");
    if (is_section) {
      if (!val.is_object()) throw SpecError(key, std::string("must be an object (got ") + type_name(val) + ")");
      for (const auto& [sub, sv] : val.items()) {
        const bool known = std::any_of(fields.begin(), fields.end(), [&](const FieldDef& f) { return f.section == key && f.name == sub; });
        if (!known) {
          std::string names;
          for (const auto& f : fields)
            if (f.section == key) names += (names.empty() ? "" : ", ") + f.name;
          throw SpecError(key + "." + sub, "unknown field (known: " + names + ")");
        }
      }
    }
  }

  json r = json::object();
  for (const auto& s : kSections) r[s] = json::object();
  auto given_value = [&](const FieldDef& f) -> const json* {
    if (f.section.empty()) return given.contains(f.name) ? &given.at(f.name) : nullptr;
    if (!given.contains(f.section)) return nullptr;
    const json& sec = given.at(f.section);
    return sec.contains(f.name) ? &sec.at(f.name) : nullptr;
  };
  auto slot = [&](const FieldDef& f) -> json& { return f.section.empty() ? r[f.name] : r[f.section][f.name]; };

  // The scene decides which fields apply.
  std::string scene = "strip2d";
  if (const json* s = given_value(fields[0])) {
    check_value(fields[0], *s, "strip2d");
    scene = s->get<std::string>();
  }
  if (scene_override) {
    if (given_value(fields[0]) && scene != *scene_override)
      throw SpecError("scene", "names \"" + scene + "\" but the request is for \"" + *scene_override + "\"");
    scene = *scene_override;
  }
  if (!scene_runnable(scene)) throw SpecError("scene", "\"" + scene + "\" is not available in this build");

  // Does the spec name a stop condition (a non-null one)? Then only those it names apply.
  bool stop_named = false, stop_given = false;
  if (given.contains("stop") && given["stop"].is_object()) {
    for (const auto& name : kStopFields) {
      if (!given["stop"].contains(name)) continue;
      stop_given = true;
      stop_named |= !given["stop"][name].is_null();
    }
  }
  if (stop_given && !stop_named)
    throw SpecError("stop", "every stop condition given is null: name at least one of time, cells, front_distance, "
                            "wall_seconds (or leave stop out for the defaults)", "stop-named");

  std::string section;
  auto finish_params = [&]() {
    // k and beta: exactly one given (or both, consistent, as in a resolved spec).
    const json* k = given.contains("params") && given["params"].contains("k") ? &given["params"]["k"] : nullptr;
    const json* b = given.contains("params") && given["params"].contains("beta") ? &given["params"]["beta"] : nullptr;
    const double phi = num(r, "params", "phi"), c0 = num(r, "params", "c0");
    if (k && b) {
      const double kb = b->get<double>() * phi * c0 / kRho0;
      if (std::fabs(kb - k->get<double>()) > 1e-9 * std::fabs(kb))
        throw SpecError("params", "give exactly one of k and beta (k = " + fmt_num(k->get<double>()) +
                                      " and beta = " + fmt_num(b->get<double>()) + " disagree)", "k-beta");
      r["params"]["k"] = *k;
      r["params"]["beta"] = *b;
    } else if (k) {
      r["params"]["k"] = *k;
      r["params"]["beta"] = k->get<double>() * kRho0 / (phi * c0);
    } else {
      const double beta = b ? b->get<double>() : 0.5;
      r["params"]["beta"] = beta;
      r["params"]["k"] = beta * phi * c0 / kRho0;
    }
  };
  for (const FieldDef& f : fields) {
    if (f.section != section) {
      if (section == "params") finish_params();
      section = f.section;
    }
    const json* v = given_value(f);
    if (!applies(f, scene)) {
      if (v) {
        std::string list;
        for (const auto& sc : f.scenes) list += (list.empty() ? "" : ", ") + sc;
        throw SpecError(f.path(), "only for scene" + std::string(f.scenes.size() > 1 ? "s " : " ") + list + " (this spec is " + scene + ")");
      }
      continue;
    }
    if (f.name == "scene") { r["scene"] = scene; continue; }
    if (v) {
      check_value(f, *v, scene);
      if (f.type == FieldType::Integer && v->is_number_float()) {
        // Stored as an integer; the range check above keeps it within a double's exact integers.
        if (!f.optional_pair) slot(f) = static_cast<std::int64_t>(v->get<double>());
      } else if (!f.optional_pair) {
        slot(f) = *v;
      }
    } else if (f.section == "stop") {
      // A spec that names a stop condition gets only the ones it names.
      slot(f) = stop_named ? json() : f.fixed_default;
    } else if (!f.optional_pair) {
      slot(f) = f.derived_default ? f.derived_default(r) : f.fixed_default;
    }
  }
  check_cross_fields(r);
  check_resources(r, limits);

  const double D = num(r, "params", "D");
  r["derived"] = {
      {"rho0", kRho0},
      {"penetration_depth", std::sqrt(D / (num(r, "params", "k") * kRho0))},
  };
  if (scene == "strip2d" || scene == "radial2d" || scene == "vertical2d") {
    // Is the nutrient quasi-static? It must relax faster than the colony grows across the
    // depletion layer (relaxation_ratio) and over the gap to the c0 boundary, which diffusion
    // crosses in nutrient_ahead^2 / D. The model used, and why.
    const double ratio = relaxation_ratio(r);
    const double c0 = num(r, "params", "c0");
    const double supply = num(r, "params", "phi") * c0 / (num(r, "params", "c_half") + c0) *
                          std::pow(num(r, "numerics", "nutrient_ahead"), 2) / num(r, "params", "D");
    const bool fast = ratio < kQuasiStaticRatio && supply < kQuasiStaticRatio;
    r["derived"]["nutrient_relaxation_ratio"] = ratio;
    r["derived"]["nutrient_supply_ratio"] = supply;
    std::string model = "time_stepped", why;
    if (scene == "strip2d") {
      model = r["numerics"]["nutrient_model"];
      const bool asked = given.contains("numerics") && given["numerics"].contains("nutrient_model");
      if (model == "quasi_static")
        why = fast ? "quasi-static as asked; it holds (relaxation and supply ratios < 0.1): the steady state in the front's "
                     "frame is solved every nutrient_dt"
                   : "quasi-static as asked, though it does not hold (relaxation or supply ratio >= 0.1): the field lags the "
                     "colony, expect an error (docs/NUMERICS.md measured +25% biomass rate at supply ratio 9)";
      else if (fast)
        why = std::string("time-stepped") + (asked ? " as asked" : "") +
              ": quasi-static holds (relaxation and supply ratios < 0.1) and would agree, but the implicit time step is "
              "cheaper (measured: 8.7 s against 68 s per run at the same biomass rate, docs/NUMERICS.md)";
      else
        why = "time-stepped: the nutrient does not relax much faster than the colony grows (relaxation or supply ratio "
              ">= 0.1), so it must be time-stepped";
    } else {
      why = std::string("time-stepped: ") + (fast ? "quasi-static would hold (relaxation and supply ratios < 0.1), but " : "") +
            "the quasi-static solve is implemented for strip2d (its front's frame) only";
    }
    r["derived"]["nutrient_model"] = model;
    r["derived"]["nutrient_model_reason"] = why;
  }
  if (r["numerics"].contains("tolerance")) {
    const std::string integ = r["numerics"].value("integrator", "");
    // A function of the resolved values only, so that a resolved spec resolves to itself.
    const double beta = num(r, "params", "beta");
    const bool loose = loose_tolerance_holds(r);
    const double tol = num(r, "numerics", "tolerance");
    std::string why;
    if (tol != (loose ? kLooseTolerance : kTightTolerance))
      why = "set by the spec (the default here: " + fmt_num(loose ? kLooseTolerance : kTightTolerance) + ")";
    else if (loose && integ == "rkc1")
      why = "0.1: beta = " + fmt_num(beta) + " <= 0.5, a smooth front, where rkc1 at 0.1 kept the strip2d front speed within 1% "
            "(+0.3% at beta = 0.5) and the roughness within its error bar";
    else if (loose)
      why = "0.1: beta = " + fmt_num(beta) + " <= 0.9, a smooth front, where rkc2 at 0.1 kept the strip2d front speed within 1% "
            "(-0.2% at beta = 0.5, +0.6% at beta = 0.9) and the roughness within its error bar, 1.8x faster than 0.03";
    else if (integ == "rkc1")
      why = "0.03: " + std::string(front_scene(r) ? "beta = " + fmt_num(beta) + " > 0.5, where rkc1 biased the front speed "
            "(+1.0% at 0.1, +0.7% at 0.03, beta = 0.9; rkc2 is the default there)" : r.at("scene").get<std::string>() + " was not measured with rkc1");
    else if (integ == "rkc2")
      why = "0.03: " + std::string(r.at("scene") == "vertical2d" ? "vertical2d was not measured at 0.1" :
            "beta = " + fmt_num(beta) + " > 0.9, where fronts branch and 0.1 lost 27% of the roughness and 5% of the biomass rate (beta = 2)");
    else
      why = "0.03: ros2 at 0.1 let growth outrun its long steps (unstable in the growing strip)";
    if (integ == "rkc2" || integ == "rkc1" || integ == "ros2") r["derived"]["tolerance_reason"] = why;
  }
  if (r["numerics"].contains("integrator") && front_scene(r)) {
    const std::string integ = r["numerics"]["integrator"];
    const double beta = num(r, "params", "beta");
    const std::string def = front_default_integrator(r);
    std::string why;
    if (integ != def)
      why = "set by the spec (the default here: " + def + ")";
    else if (def == "rkc1")
      why = "rkc1: beta = " + fmt_num(beta) + " <= 0.5, a smooth front, where rkc1 at tolerance 0.1 kept the strip2d front speed "
            "within 1% (+0.3%) and the roughness within its error bar in half of rkc2's stages (radial2d to 2e5 cells: 1.4x faster)";
    else
      why = "rkc2: beta = " + fmt_num(beta) + " > 0.5, where rkc1 biased the strip2d front speed by +1.0% at tolerance 0.1 "
            "and +0.7% at 0.03 (beta = 0.9), and rkc2 at 0.1 by +0.4%";
    r["derived"]["integrator_reason"] = why;
  }
  if (r["params"].contains("E")) {
    const double E = num(r, "params", "E"), zeta = num(r, "params", "zeta");
    r["derived"]["front_speed_estimate"] = speed_estimate(r);
    r["derived"]["front_speed_estimate_unit"] = "um/h";
    r["derived"]["G"] = E / (zeta * D);  // E / (mu D rho0) with mu rho0 = zeta / d, d = 1 um
  }


  ResolvedSpec out;
  out.given = given;
  out.given.erase("derived");  // output only: recomputed, never stored as given
  out.resolved = r;
  out.config = to_config(r);
  out.config.limits = limits;
  out.config.spec_json = out.given.dump();
  out.config.resolved_spec_json = r.dump();
  return out;
}

ResolvedSpec resolve_spec_text(const std::string& text, const std::optional<std::string>& scene_override,
                               const RunLimits& limits) {
  return resolve_spec(parse_json(text), scene_override, limits);
}

namespace {

// The checks beyond a JSON Schema's reach (SpecError::rule), listed in the schema itself so that
// a validator's user knows what else `colony validate` refuses.
json cross_field_rules() {
  return {
      {"k-beta", "params.k and params.beta both given must agree: beta = k rho0 / (phi c0)"},
      {"stop-named", "a stop block whose conditions are all null names none: give one, or leave stop out"},
      {"uptake-height-column", "vertical2d: params.uptake_height applies to params.uptake = column only"},
      {"strip-width", "strip2d: params.width >= 2 (aspect_ratio (1 + division_noise) + numerics.skin)"},
      {"strip-grid", "strip2d: params.width / numerics.grid_spacing >= 3"},
      {"domain-grid", "1D scenes: numerics.domain_length / numerics.grid_spacing >= 10"},
      {"domain-fit", "1D scenes: initial_length + domain_margin < domain_length, and agents1d's initial_length >= the longest cell"},
      {"limit-cells", "stop.cells within the runner's cell limit (derived.limits.cells)"},
      {"limit-wall", "stop.wall_seconds within the runner's wall-clock limit"},
      {"limit-grid", "the nutrient grid the run would hold (estimated from the domain, or the largest colony the limits allow) within the runner's limit"},
      {"limit-samples", "stop.time / output.metrics_interval within the runner's sample limit"},
      {"limit-snapshots", "stop.time / output.snapshot_interval within the runner's snapshot limit"},
  };
}

// The properties (top level and sections) a spec of `scene` may have, or of any scene.
json schema_properties(const std::optional<std::string>& scene) {
  json props = json::object();
  for (const auto& s : kSections)
    props[s] = {{"type", "object"}, {"additionalProperties", false}, {"properties", json::object()}};
  for (const FieldDef& f : field_definitions()) {
    if (scene && !applies(f, *scene)) continue;
    json p;
    switch (f.type) {
      case FieldType::Number: p["type"] = f.nullable ? json::array({"number", "null"}) : json("number"); break;
      case FieldType::Integer: p["type"] = f.nullable ? json::array({"integer", "null"}) : json("integer"); break;
      case FieldType::String:
        p["type"] = "string";
        if (f.choices.empty() && !f.scene_choices) {
          p["maxLength"] = f.max_length;
          p["pattern"] = "^[ -~]*$";
        } else {
          p["enum"] = scene ? choices_for(f, *scene) : f.choices;
        }
        break;
      case FieldType::Boolean: p["type"] = "boolean"; break;
    }
    if (f.minimum) p[f.exclusive_minimum ? "exclusiveMinimum" : "minimum"] = *f.minimum;
    if (f.maximum) p["maximum"] = *f.maximum;
    std::string desc = f.description;
    if (!f.unit.empty()) { p["x-unit"] = f.unit; desc += " [" + f.unit + "]"; }
    if (!f.default_rule.empty()) { p["x-default-rule"] = f.default_rule; desc += " Default: " + f.default_rule + "."; }
    else if (!f.fixed_default.is_null()) p["default"] = f.fixed_default;
    if (!f.scenes.empty()) p["x-scenes"] = f.scenes;
    if (f.name == "scene" && scene) {
      p["enum"] = json::array({*scene});
      p["default"] = *scene;
    }
    p["description"] = desc;
    if (f.section.empty()) props[f.name] = p;
    else props[f.section]["properties"][f.name] = p;
  }
  props["derived"] = {{"type", "object"},
                      {"description", "Output only: quantities computed from the parameters (ignored on input)."}};
  return props;
}

}  // namespace

json json_schema(const std::optional<std::string>& scene) {
  json schema = {
      {"$schema", "https://json-schema.org/draft/2020-12/schema"},
      {"$id", "urn:colony:run-spec"},
      {"title", scene ? "colony run spec (" + *scene + ")" : std::string("colony run spec")},
      {"type", "object"},
      {"additionalProperties", false},
      {"properties", schema_properties(scene)},
      {"x-cross-field-rules", cross_field_rules()},
  };
  if (!scene) {
    // Each scene allows its own fields and choices: a spec (no scene: strip2d) must also match
    // its scene's schema, as colony validate --scene would check it.
    json all_of = json::array();
    for (const auto& sc : kScenes) {
      json cond = {{"properties", {{"scene", {{"const", sc}}}}}};
      if (sc != "strip2d") cond["required"] = json::array({"scene"});
      all_of.push_back({{"if", cond}, {"then", {{"properties", schema_properties(sc)}, {"additionalProperties", false}}}});
    }
    schema["allOf"] = all_of;
  }
  return schema;
}

std::string spec_reference_markdown() {
  std::ostringstream o;
  o << "# Run spec reference\n\n"
       "Generated from the field table in `api/run_spec.cpp` by `colony spec-doc`; a test keeps this\n"
       "file equal to it. The JSON Schema (`colony schema`, `GET /processes/{id}`) comes from the same\n"
       "table. Units: length um, time h, stress Pa, nutrient in units of c0. Unknown fields are errors;\n"
       "every error names the field's JSON path and the reason.\n\n"
       "The resolved spec (`colony validate`, `/parameters/resolved_spec` in a result file) has every\n"
       "field filled in, both `k` and `beta`, and a `derived` block (front speed estimate, G =\n"
       "E / (mu D rho0), penetration depth) that is ignored on input. A resolved spec resolves to itself.\n";
  std::string section = "-";
  for (const FieldDef& f : field_definitions()) {
    if (f.section != section) {
      section = f.section;
      o << "\n## " << (section.empty() ? "Top level" : "`" + section + "`") << "\n\n"
        << "| field | type | unit | default | range | scenes | meaning |\n"
        << "|---|---|---|---|---|---|---|\n";
    }
    std::string type = f.type == FieldType::Number ? "number" : f.type == FieldType::Integer ? "integer"
                       : f.type == FieldType::String ? "string" : "boolean";
    if (f.nullable) type += " or null";
    std::string range;
    if (!f.choices.empty()) {
      for (const auto& c : f.choices) range += (range.empty() ? "" : ", ") + ("`" + c + "`");
    } else if (f.minimum || f.maximum) {
      range = (f.minimum ? (f.exclusive_minimum ? "> " : ">= ") + fmt_num(*f.minimum) : std::string()) +
              (f.minimum && f.maximum ? ", " : "") + (f.maximum ? "<= " + fmt_num(*f.maximum) : std::string());
    }
    std::string def = !f.default_rule.empty() ? f.default_rule
                      : f.optional_pair        ? (f.name == "beta" ? "0.5 (when k is not given)" : "from beta")
                      : f.fixed_default.dump();
    std::string scenes;
    for (const auto& s : f.scenes) scenes += (scenes.empty() ? "" : ", ") + s;
    o << "| `" << f.name << "` | " << type << " | " << f.unit << " | " << def << " | " << range << " | "
      << (scenes.empty() ? "all" : scenes) << " | " << f.description << " |\n";
  }
  return o.str();
}

}  // namespace colony::api
