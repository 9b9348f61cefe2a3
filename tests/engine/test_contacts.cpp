#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include <omp.h>

#include "engine/agents2d/growth.hpp"
#include "engine/core/parallel.hpp"
#include "engine/mechanics/cells.hpp"
#include "engine/mechanics/contact_forces.hpp"
#include "engine/mechanics/geometry.hpp"
#include "engine/mechanics/neighbour_list.hpp"

namespace colony {
namespace {

constexpr double kE = 4e6, kD = 1.0;

// A dense, jammed-ish random packing of rods.
Cells random_packing(int n, double box, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> pos(0, box), ang(0, 2 * std::numbers::pi), len(2, 4);
  Cells c;
  for (int i = 0; i < n; ++i) {
    const double t = ang(rng), l = len(rng);
    c.add(pos(rng), pos(rng), std::cos(t), std::sin(t), l, rod_area(l, kD), 5, i);
  }
  return c;
}

// Hertz energy of a pair at separation s of the axes: (2/5) E d^(1/2) h^(5/2).
double pair_energy(const Cells& c, int i, int j) {
  const double ai = 0.5 * (c.length[i] - kD), aj = 0.5 * (c.length[j] - kD);
  const auto p = closest_points_on_segments(c.x[i] - c.x[j], c.y[i] - c.y[j], c.ux[i], c.uy[i], ai, c.ux[j], c.uy[j], aj);
  const double h = std::max(kD - std::hypot(p.dx, p.dy), 0.0);
  return 0.4 * kE * std::sqrt(kD) * std::pow(h, 2.5);
}

TEST(HertzContacts, ForcesSumToZeroAndTorquesBalance) {
  Cells c = random_packing(400, 22, 5);
  NeighbourList nl;
  nl.build(c, 0, kD, 0.3);
  HertzContacts hc;
  hc.compute(c, nl, 0, kE, kD, Wall{});
  const ContactStats st = hc.overlap_stats();
  ASSERT_GT(st.contacts, 300);
  double fx = 0, fy = 0, tau = 0, scale = 0;
  for (std::size_t i = 0; i < c.size(); ++i) {
    fx += hc.fx[i];
    fy += hc.fy[i];
    // Total angular momentum balance about the origin: r x F + T.
    tau += c.x[i] * hc.fy[i] - c.y[i] * hc.fx[i] + hc.torque[i];
    scale += std::hypot(hc.fx[i], hc.fy[i]);
  }
  EXPECT_LT(std::fabs(fx), 1e-12 * scale);
  EXPECT_LT(std::fabs(fy), 1e-12 * scale);
  EXPECT_LT(std::fabs(tau), 1e-10 * scale * 22);
}

// The chunked evaluation against the obvious one: every pair of rods, summed directly. A
// periodic box of 6000 rods gives ~20 chunks, pairs across the wrap, and two threads.
TEST(HertzContacts, ChunkedSumsMatchDirectSumsAndDoNotDependOnThreads) {
  const double box = 120, period = box;
  Cells c = random_packing(6000, box, 11);
  NeighbourList nl;
  nl.build(c, period, kD, 0.3);
  ASSERT_GT(nl.pairs(), 16000u);
  omp_set_num_threads(2);
  HertzContacts two;
  two.compute(c, nl, period, kE, kD, Wall{});
  omp_set_num_threads(1);
  HertzContacts one;
  one.compute(c, nl, period, kE, kD, Wall{});
  omp_set_num_threads(2);
  for (std::size_t i = 0; i < c.size(); ++i) {
    ASSERT_EQ(one.fx[i], two.fx[i]) << i;
    ASSERT_EQ(one.fy[i], two.fy[i]) << i;
    ASSERT_EQ(one.torque[i], two.torque[i]) << i;
    ASSERT_EQ(one.stiffness[i], two.stiffness[i]) << i;
    ASSERT_EQ(one.max_overlap[i], two.max_overlap[i]) << i;
  }
  // Reference: the listed pairs, each as the list orients it, summed directly in list order
  // (the pair itself does not depend on the orientation: test_geometry.cpp).
  const std::size_t n = c.size();
  std::vector<double> fx(n, 0), fy(n, 0), tq(n, 0), k(n, 0), hm(n, 0);
  const double esd = kE * std::sqrt(kD);
  for (std::size_t q = 0; q < nl.pairs(); ++q) {
      const std::size_t i = nl.first()[q], j = nl.second()[q];
      double dx = c.x[i] - c.x[j];
      dx -= period * std::nearbyint(dx / period);
      const double dy = c.y[i] - c.y[j];
      const auto p = closest_points_on_segments(dx, dy, c.ux[i], c.uy[i], 0.5 * (c.length[i] - kD), c.ux[j], c.uy[j],
                                                0.5 * (c.length[j] - kD));
      const double dist = std::hypot(p.dx, p.dy);
      const double h = kD - dist;
      if (h <= 0) continue;
      const bool crossed = dist < 1e-12;  // the kernel's rule: push along j's perpendicular
      const double f = esd * std::pow(h, 1.5), nx = crossed ? -c.uy[j] : p.dx / dist,
                   ny = crossed ? c.ux[j] : p.dy / dist;
      fx[i] += f * nx; fy[i] += f * ny; fx[j] -= f * nx; fy[j] -= f * ny;
      tq[i] += p.s * (c.ux[i] * f * ny - c.uy[i] * f * nx);
      tq[j] -= p.t * (c.ux[j] * f * ny - c.uy[j] * f * nx);
      k[i] += 1.5 * esd * std::sqrt(h); k[j] += 1.5 * esd * std::sqrt(h);
      hm[i] = std::max(hm[i], h / kD); hm[j] = std::max(hm[j], h / kD);
  }
  double scale = 0;
  for (std::size_t i = 0; i < n; ++i) scale = std::max(scale, std::hypot(fx[i], fy[i]));
  int touching = 0;
  for (std::size_t i = 0; i < n; ++i) {
    touching += k[i] > 0;
    EXPECT_NEAR(two.fx[i], fx[i], 1e-10 * scale) << i;
    EXPECT_NEAR(two.fy[i], fy[i], 1e-10 * scale) << i;
    EXPECT_NEAR(two.torque[i], tq[i], 1e-10 * scale * 4) << i;
    EXPECT_NEAR(two.stiffness[i], k[i], 1e-10 * (k[i] + 1)) << i;
    EXPECT_NEAR(two.max_overlap[i], hm[i], 1e-12) << i;
  }
  EXPECT_GT(touching, 2000);
}

// A packing set up like a strip's active layer as rkc2 sees it: a third of the cells frozen, some
// rods on the wall at y = 0.5, and divisions after the list build, whose pairs (with frozen
// neighbours too) are appended.
// Periodic in x over its 120 um box.
struct DividedPacking {
  Cells cells;
  NeighbourList list;
  double period = 120;
  Wall wall{true, 0.5};
};
DividedPacking divided_packing(std::uint64_t seed, double skin) {
  DividedPacking d;
  const double box = d.period;
  d.cells = random_packing(6000, box, seed);
  Cells& c = d.cells;
  for (std::size_t i = 0; i < c.size(); i += 3) c.frozen[i] = 1;
  for (std::size_t i = 0; i < c.size(); ++i) c.y[i] += 1.0;
  for (std::size_t i = 1; i < c.size(); i += 6) { c.length[i] = c.div_length[i] + 0.1; c.mass[i] = rod_area(c.length[i], kD); }
  d.list.build(c, box, kD, skin);
  PhysicsParams params;
  std::int64_t next_id = 100000;
  Growth growth;
  const auto div = growth.divide(c, params, 1, next_id);
  EXPECT_GT(div.size(), 500u);
  d.list.add_daughters(div, c, std::vector<double>(div.size(), 0.0), 0.5 * 5.1 * params.division_angle_noise);
  EXPECT_GT(d.list.pairs(), d.list.built_pairs());
  return d;
}

// rkc2's inner stages: a forces-only pass gives the mobile cells' forces of a full pass, bit
// for bit, with a wall, and leaves everything else as the last full pass made it.
TEST(HertzContacts, ForcesOnlyPassMatchesTheFullPassOnMobileCells) {
  DividedPacking d = divided_packing(13, 0.3);
  ASSERT_FALSE(HasFailure());
  auto& [c, nl, period, wall] = d;
  HertzContacts hc;
  hc.compute(c, nl, period, kE, kD, wall);
  const HertzContacts start = hc;
  // Move every mobile cell a little, then evaluate both ways.
  for (std::size_t i = 0; i < c.size(); ++i)
    if (!c.frozen[i]) { c.x[i] += 0.01 * std::sin(static_cast<double>(i)); c.y[i] += 0.01 * std::cos(static_cast<double>(i)); }
  HertzContacts full = start;
  const ContactStats sf = full.compute(c, nl, period, kE, kD, wall);
  hc.forces_only = true;
  const ContactStats sl = hc.compute(c, nl, period, kE, kD, wall);
  EXPECT_EQ(sl.max_overlap, sf.max_overlap);
  int walled = 0;
  for (std::size_t i = 0; i < c.size(); ++i) {
    if (c.frozen[i]) {
      ASSERT_EQ(hc.fx[i], start.fx[i]) << i;  // untouched
      ASSERT_EQ(hc.fy[i], start.fy[i]) << i;
      ASSERT_EQ(hc.torque[i], start.torque[i]) << i;
    } else {
      ASSERT_EQ(hc.fx[i], full.fx[i]) << i;
      ASSERT_EQ(hc.fy[i], full.fy[i]) << i;
      ASSERT_EQ(hc.torque[i], full.torque[i]) << i;
    }
    ASSERT_EQ(hc.stiffness[i], start.stiffness[i]) << i;
    ASSERT_EQ(hc.rotational_stiffness[i], start.rotational_stiffness[i]) << i;
    ASSERT_EQ(hc.max_overlap[i], start.max_overlap[i]) << i;
    walled += c.y[i] < 2.5 && !c.frozen[i];
  }
  EXPECT_GT(walled, 20);
  EXPECT_NE(full.stiffness, start.stiffness);  // the full pass did change them
  EXPECT_EQ(hc.overlap_stats().sum_overlap, start.overlap_stats().sum_overlap);
  EXPECT_NE(full.overlap_stats().sum_overlap, start.overlap_stats().sum_overlap);
  // After a rebuild (which may reorder cells) a forces-only pass is a full one.
  nl.build(c, period, kD, 0.3);
  hc.compute(c, nl, period, kE, kD, wall);
  full.compute(c, nl, period, kE, kD, wall);
  EXPECT_EQ(hc.stiffness, full.stiffness);
}

// rkc2's inner stages again: with near_skin set, a forces-only pass evaluates only the pairs that
// were within near_skin of touching at the full pass while no cell has moved near_skin / 2 since,
// and gives the same forces as the whole list, bit for bit, on one thread or two.
// Each mobile cell of `start` moved by up to `reach` (a translation and a turn whose end-point
// sweep adds up to it) in a random direction.
void move_mobile_cells(Cells& c, const Cells& start, double reach, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> ang(0, 2 * std::numbers::pi);
  c = start;
  for (std::size_t i = 0; i < c.size(); ++i) {
    if (c.frozen[i]) continue;
    const double a = ang(rng), th = 0.3 * reach / (0.5 * c.length[i]) * std::cos(a);
    c.x[i] += 0.7 * reach * std::cos(a); c.y[i] += 0.7 * reach * std::sin(a);
    const double ux = c.ux[i], uy = c.uy[i];
    c.ux[i] = std::cos(th) * ux - std::sin(th) * uy;
    c.uy[i] = std::sin(th) * ux + std::cos(th) * uy;
  }
}

// The passes split their pairs between threads where an AdaptiveSplit says, moved by timing;
// the forces must not depend on where: forced splits on two threads give one thread's bits.
TEST(HertzContacts, ForcesDoNotDependOnWhereThePassSplitsItsPairs) {
  DividedPacking d = divided_packing(19, 1.0);
  ASSERT_FALSE(HasFailure());
  auto& [c, nl, period, wall] = d;
  std::mt19937_64 rng(5);
  const Cells start = c;
  Cells moved = c;
  move_mobile_cells(moved, start, 0.1, rng);
  omp_set_num_threads(1);
  HertzContacts one;
  one.near_skin = 0.4;
  one.compute(c, nl, period, kE, kD, wall);
  one.forces_only = true;
  one.compute(moved, nl, period, kE, kD, wall);
  ASSERT_GT(one.near_passes, 0);
  omp_set_num_threads(2);
  for (const double cut : {0.1, 0.3, 0.5, 0.9}) {
    HertzContacts two;
    two.near_skin = 0.4;
    two.split_full.set({0.0, cut, 1.0});
    two.compute(c, nl, period, kE, kD, wall);
    two.forces_only = true;
    two.split_near.set({0.0, 1.0 - cut, 1.0});
    two.compute(moved, nl, period, kE, kD, wall);
    EXPECT_EQ(two.near_passes, 1);
    for (std::size_t i = 0; i < c.size(); ++i) {
      ASSERT_EQ(two.fx[i], one.fx[i]) << cut << " " << i;
      ASSERT_EQ(two.fy[i], one.fy[i]) << cut << " " << i;
      ASSERT_EQ(two.torque[i], one.torque[i]) << cut << " " << i;
      ASSERT_EQ(two.stiffness[i], one.stiffness[i]) << cut << " " << i;
      ASSERT_EQ(two.rotational_stiffness[i], one.rotational_stiffness[i]) << cut << " " << i;
      ASSERT_EQ(two.max_overlap[i], one.max_overlap[i]) << cut << " " << i;
    }
    // The whole list, forces only (near_skin 0: no near pairs), split there too.
    HertzContacts all_two = two, all_one = one;
    all_two.near_skin = all_one.near_skin = 0;
    all_two.split_all.set({0.0, cut, 1.0});
    all_two.compute(moved, nl, period, kE, kD, wall);
    omp_set_num_threads(1);
    all_one.compute(moved, nl, period, kE, kD, wall);
    omp_set_num_threads(2);
    EXPECT_EQ(all_two.far_passes, two.far_passes + 1);
    EXPECT_EQ(all_two.fx, all_one.fx) << cut;
    EXPECT_EQ(all_two.fy, all_one.fy) << cut;
    EXPECT_EQ(all_two.torque, all_one.torque) << cut;
  }
}

TEST(HertzContacts, NearPairPassMatchesTheWholeList) {
  DividedPacking d = divided_packing(17, 1.0);
  ASSERT_FALSE(HasFailure());
  auto& [c, nl, period, wall] = d;
  const double skin = 0.2;
  HertzContacts near;
  near.near_skin = skin;
  near.compute(c, nl, period, kE, kD, wall);
  HertzContacts whole;  // its own full pass, no near marks
  whole.compute(c, nl, period, kE, kD, wall);
  const Cells start = c;
  std::mt19937_64 rng(5);
  auto move = [&](double reach) { move_mobile_cells(c, start, reach, rng); };
  near.forces_only = whole.forces_only = true;
  std::int64_t near_before = 0, far_before = 0;
  for (const double reach : {0.0, 0.5 * skin * 0.99, 0.5 * skin * 1.5, 0.5 * skin * 0.5}) {
    move(reach);
    std::vector<double> fx1, fy1, t1;
    for (const int threads : {1, 2}) {
      omp_set_num_threads(threads);
      near.forces_only = false;
      near.compute(start, nl, period, kE, kD, wall);  // marks again: the next pass gathers on `threads`
      near.forces_only = true;
      near_before = near.near_passes; far_before = near.far_passes;
      const ContactStats sn = near.compute(c, nl, period, kE, kD, wall);
      const ContactStats sw = whole.compute(c, nl, period, kE, kD, wall);
      // Past half the near skin the marks no longer hold: the pass marks the near pairs again at
      // its own pose (counted with the passes on the whole list), then takes them.
      const bool marks_held = reach <= 0.5 * skin;
      EXPECT_EQ(near.near_passes - near_before, 1) << reach;
      EXPECT_EQ(near.far_passes - far_before, marks_held ? 0 : 1) << reach;
      EXPECT_EQ(sn.max_overlap, sw.max_overlap) << reach;
      for (std::size_t i = 0; i < c.size(); ++i) {
        ASSERT_EQ(near.fx[i], whole.fx[i]) << i << " reach " << reach << " threads " << threads;
        ASSERT_EQ(near.fy[i], whole.fy[i]) << i;
        ASSERT_EQ(near.torque[i], whole.torque[i]) << i;
      }
      if (threads == 1) {
        fx1 = near.fx; fy1 = near.fy; t1 = near.torque;
      } else {  // forces-only passes, with daughters' pairs and a wall, are the same on 1 and 2 threads
        EXPECT_EQ(near.fx, fx1) << reach;
        EXPECT_EQ(near.fy, fy1) << reach;
        EXPECT_EQ(near.torque, t1) << reach;
      }
    }
  }
  EXPECT_EQ(whole.near_passes, 0);
  // A pass with another skin than the marks were made with marks them again.
  move(0.0);
  near_before = near.near_passes;
  far_before = near.far_passes;
  near.near_skin = 2 * skin;
  near.compute(c, nl, period, kE, kD, wall);
  EXPECT_EQ(near.near_passes, near_before + 1);
  EXPECT_EQ(near.far_passes, far_before + 1);
  whole.compute(c, nl, period, kE, kD, wall);
  EXPECT_EQ(near.fx, whole.fx);
  EXPECT_EQ(near.torque, whole.torque);
  near.near_skin = skin;
  omp_set_num_threads(2);
  ASSERT_GT(near.near_pairs(), 0u);
  EXPECT_LT(near.near_pairs(), nl.pairs() * 3 / 4);  // the skin holds many pairs that do not touch
  // Cells moved by reach 0.099 come closer to near pairs than they were: the test saw contacts
  // change, not just the start's forces again.
  move(0.5 * skin * 0.99);
  near.compute(c, nl, period, kE, kD, wall);
  HertzContacts fresh;
  fresh.compute(start, nl, period, kE, kD, wall);
  int changed = 0;
  for (std::size_t i = 0; i < c.size(); ++i) changed += !c.frozen[i] && near.fx[i] != fresh.fx[i];
  EXPECT_GT(changed, 1000);
}

// A few cells moved past near_skin / 2 (late in a step of a 1e6-cell colony some cell nearly
// always has) need not send the pass to the whole list: their pairs outside the near ones are
// evaluated, and while none of them touches or pulls, the near pairs give the whole list's
// forces. When one does, the pass falls back to the whole list. Bit for bit either way, with
// overlaps and their statistics too, on 1 and 2 threads, with cell-cell adhesion.
// The exact axis distance of pair (i, j), and the unit vector from j's closest point to i's.
double exact_distance(const Cells& c, std::uint32_t i, std::uint32_t j, double period, double& nx, double& ny) {
  double dx = c.x[i] - c.x[j];
  dx -= period * std::nearbyint(dx / period);
  const SegmentPair sp = closest_points_on_segments(dx, c.y[i] - c.y[j], c.ux[i], c.uy[i], 0.5 * (c.length[i] - kD),
                                                    c.ux[j], c.uy[j], 0.5 * (c.length[j] - kD), kExactDistance);
  const double dist = std::hypot(sp.dx, sp.dy);
  nx = sp.dx / dist; ny = sp.dy / dist;
  return dist;
}

TEST(HertzContacts, NearPairPassFollowsCellsThatMovedPastHalfTheSkin) {
  DividedPacking d = divided_packing(29, 1.0);
  ASSERT_FALSE(HasFailure());
  auto& [c, nl, period, wall] = d;
  const double skin = 0.2;
  const Adhesion adhesion{0.02 * kE, 0.0, 0.1};  // a pull within 0.1 um of touching
  const Cells start = c;
  std::mt19937_64 rng(11);
  // Listed pairs of two mobile cells, apart by more than the near skin (and the adhesion range)
  // at the start: one built, one appended (a daughter's). Moving a cell straight at the other
  // makes them touch, or only pull.
  auto far_pair = [&](std::size_t p0, std::size_t p1) {
    for (std::size_t p = p0; p < p1; ++p) {
      const std::uint32_t i = nl.first()[p], j = nl.second()[p];
      double nx, ny;
      const double dist = exact_distance(c, i, j, period, nx, ny);
      if (!c.frozen[i] && !c.frozen[j] && dist > kD + adhesion.range + skin + 0.1 && dist < kD + 0.9) return p;
    }
    return nl.pairs();
  };
  const std::size_t built_far = far_pair(0, nl.built_pairs()), appended_far = far_pair(nl.built_pairs(), nl.pairs());
  ASSERT_LT(built_far, nl.pairs());
  ASSERT_LT(appended_far, nl.pairs());
  const std::size_t nb = nl.cell_start().size() - 1;  // cells known at the build
  ASSERT_TRUE(nl.first()[appended_far] >= nb || nl.second()[appended_far] >= nb);  // a daughter's pair
  enum class Case { kApart, kTouch, kTouchBothShrunk, kTouchAppended, kPull, kAllMoved };
  for (const int threads : {1, 2}) {
    omp_set_num_threads(threads);
    HertzContacts near, whole;
    near.near_skin = skin;
    near.compute(start, nl, period, kE, kD, wall, adhesion);
    whole.compute(start, nl, period, kE, kD, wall, adhesion);
    for (const Case k : {Case::kApart, Case::kTouch, Case::kTouchBothShrunk, Case::kTouchAppended, Case::kPull,
                         Case::kAllMoved}) {
      // Every mobile cell moves by up to a quarter of the skin; 40 of them also shrink by 0.3 um
      // (past the half skin by the drift bound, but a shorter axis comes no closer to anything).
      move_mobile_cells(c, start, 0.25 * skin, rng);
      int shrunk = 0;
      for (std::size_t i = 1; i < c.size() && shrunk < 40; i += 97)
        if (!c.frozen[i]) { c.length[i] -= 0.3; ++shrunk; }
      if (k == Case::kAllMoved) {  // every mobile cell past the half skin: the whole list is cheaper
        for (std::size_t i = 0; i < c.size(); ++i)
          if (!c.frozen[i]) c.x[i] += 0.6 * skin;
      } else if (k != Case::kApart) {
        const std::size_t p = k == Case::kTouchAppended ? appended_far : built_far;
        const std::uint32_t i = nl.first()[p], j = nl.second()[p];
        if (k == Case::kTouchBothShrunk) c.length[j] -= 0.3;  // both cells of the pair past the limit
        double nx, ny;
        const double dist = exact_distance(c, i, j, period, nx, ny);
        const double step = dist - kD + (k == Case::kPull ? -0.05 : 0.05);  // pull: a 0.05 um gap
        c.x[i] -= step * nx;
        c.y[i] -= step * ny;
      }
      // A pair that came to touch (or pull) joins the near pairs; the second pass at the same
      // pose finds nothing new to join.
      const bool joins = k != Case::kApart && k != Case::kAllMoved, whole_list = k == Case::kAllMoved;
      for (const bool overlaps : {false, true}) {
        for (const int again : {0, 1}) {
          const std::int64_t checks = near.moved_cell_checks, far = near.far_passes, joined = near.near_joined;
          near.forces_only = true;
          near.with_overlaps = overlaps;
          const ContactStats sn = near.compute(c, nl, period, kE, kD, wall, adhesion);
          near.forces_only = near.with_overlaps = false;
          const ContactStats sw = whole.compute(c, nl, period, kE, kD, wall, adhesion);  // a full pass
          const auto what = ::testing::Message() << "case " << static_cast<int>(k) << " overlaps " << overlaps
                                                 << " pass " << again << " threads " << threads;
          EXPECT_EQ(near.moved_cell_checks - checks, whole_list ? 0 : 1) << what;
          // Every cell past the half skin: the pass marks the near pairs again at its own pose
          // (counted with the passes on the whole list); the next one at that pose uses them.
          EXPECT_EQ(near.far_passes - far, whole_list && again == 0 ? 1 : 0) << what;
          if (joins && again == 0) {
            EXPECT_GE(near.near_joined - joined, 1) << what;
          } else {
            EXPECT_EQ(near.near_joined - joined, 0) << what;
          }
          EXPECT_EQ(sn.max_overlap, sw.max_overlap) << what;
          if (overlaps) {
            const ContactStats a = near.overlap_stats(), b = whole.overlap_stats();
            EXPECT_EQ(a.sum_overlap, b.sum_overlap) << what;
            EXPECT_EQ(a.contacts, b.contacts) << what;
            EXPECT_EQ(a.max_overlap, b.max_overlap) << what;
          }
          for (std::size_t i = 0; i < c.size(); ++i) {
            if (c.frozen[i]) continue;
            ASSERT_EQ(near.fx[i], whole.fx[i]) << i << " " << what;
            ASSERT_EQ(near.fy[i], whole.fy[i]) << i << " " << what;
            ASSERT_EQ(near.torque[i], whole.torque[i]) << i << " " << what;
            if (overlaps) {
              ASSERT_EQ(near.max_overlap[i], whole.max_overlap[i]) << i << " " << what;
            }
          }
          // The near pass's marks are those of the start pose; the next pass starts from them again.
          if (again == 1) near.compute(start, nl, period, kE, kD, wall, adhesion);
        }
      }
    }
  }
  omp_set_num_threads(2);
}

// A pair that joins the near pairs after they were gathered is added to the passes as a patch
// (its terms, and its cells' sums again in pair order) instead of gathering them all again:
// the same forces, bit for bit, as the whole list, for a built and an appended pair joining in
// two passes, on 1 and 2 threads. A pass with_overlaps gathers them (overlap_stats sums the
// gathered ones).
TEST(HertzContacts, JoinedPairsArePatchedInWithoutGatheringTheNearPairsAgain) {
  DividedPacking d = divided_packing(29, 1.0);
  ASSERT_FALSE(HasFailure());
  Cells& c = d.cells;
  const NeighbourList& nl = d.list;
  const double period = d.period;
  const Wall wall{};  // with a wall a join gathers again (the wall's terms follow the pairs')
  const double skin = 0.2;
  const Cells start = c;
  auto far_pair = [&](std::size_t p0, std::size_t p1, std::uint32_t avoid) {
    for (std::size_t p = p0; p < p1; ++p) {
      const std::uint32_t i = nl.first()[p], j = nl.second()[p];
      double nx, ny;
      const double dist = exact_distance(c, i, j, period, nx, ny);
      if (!c.frozen[i] && !c.frozen[j] && i != avoid && j != avoid && dist > kD + skin + 0.1 && dist < kD + 0.9) return p;
    }
    return nl.pairs();
  };
  const std::size_t built_far = far_pair(0, nl.built_pairs(), ~0u);
  ASSERT_LT(built_far, nl.pairs());
  const std::size_t appended_far = far_pair(nl.built_pairs(), nl.pairs(), nl.first()[built_far]);
  ASSERT_LT(appended_far, nl.pairs());
  auto touch = [&](std::size_t p) {  // moves the pair's first cell to overlap its second by 0.05 um
    const std::uint32_t i = nl.first()[p], j = nl.second()[p];
    double nx, ny;
    const double step = exact_distance(c, i, j, period, nx, ny) - kD + 0.05;
    c.x[i] -= step * nx;
    c.y[i] -= step * ny;
  };
  std::vector<double> fx1;
  for (const int threads : {1, 2}) {
    omp_set_num_threads(threads);
    std::mt19937_64 rng(3);
    HertzContacts near, whole;
    near.near_skin = skin;
    c = start;
    near.compute(c, nl, period, kE, kD, wall);
    near.forces_only = true;
    near.compute(c, nl, period, kE, kD, wall);  // gathers the near pairs
    ASSERT_EQ(near.near_gathers, 1);
    move_mobile_cells(c, start, 0.25 * skin, rng);
    auto expect_whole = [&](const char* what, bool overlaps) {
      near.with_overlaps = overlaps;
      const std::int64_t passes = near.near_passes;
      const ContactStats sn = near.compute(c, nl, period, kE, kD, wall);
      const ContactStats sw = whole.compute(c, nl, period, kE, kD, wall);  // a full pass
      EXPECT_EQ(near.near_passes - passes, 1) << what;
      EXPECT_EQ(sn.max_overlap, sw.max_overlap) << what;
      for (std::size_t i = 0; i < c.size(); ++i) {
        if (c.frozen[i]) continue;
        ASSERT_EQ(near.fx[i], whole.fx[i]) << i << " " << what << " threads " << threads;
        ASSERT_EQ(near.fy[i], whole.fy[i]) << i << " " << what;
        ASSERT_EQ(near.torque[i], whole.torque[i]) << i << " " << what;
        if (overlaps) {
          ASSERT_EQ(near.max_overlap[i], whole.max_overlap[i]) << i << " " << what;
        }
      }
      if (overlaps) {
        const ContactStats a = near.overlap_stats(), b = whole.overlap_stats();
        EXPECT_EQ(a.sum_overlap, b.sum_overlap) << what;
        EXPECT_EQ(a.contacts, b.contacts) << what;
      }
    };
    // (The moved cell may reach more than the chosen pair.)
    touch(built_far);
    expect_whole("a built pair joins", false);
    const std::int64_t joined = near.near_joined;
    EXPECT_GE(joined, 1);
    expect_whole("the same pose again", false);
    EXPECT_EQ(near.near_joined, joined);
    touch(appended_far);
    expect_whole("an appended pair joins too", false);
    EXPECT_GT(near.near_joined, joined);
    EXPECT_EQ(near.near_gathers, 1);  // patched, not gathered
    const std::int64_t all_joined = near.near_joined;
    expect_whole("with overlaps", true);
    EXPECT_EQ(near.near_gathers, 2);
    EXPECT_EQ(near.near_joined, all_joined);
    if (threads == 1) fx1 = near.fx;
    else EXPECT_EQ(near.fx, fx1);
  }
  omp_set_num_threads(2);
}

TEST(HertzContacts, ForcesOnlyPassWithOverlapsMatchesAFullPass) {
  // rkc2's last stage before growth: forces, the mobile cells' largest overlaps and the overlap
  // statistics must be those of a full pass, bit for bit, on the near pairs and on the whole
  // list (past the near skin), on 1 and 2 threads.
  DividedPacking d = divided_packing(23, 1.0);
  ASSERT_FALSE(HasFailure());
  auto& [c, nl, period, wall] = d;
  ASSERT_GE(nl.pairs(), 2 * kParallelMinItems);  // the threaded paths run
  const double skin = 0.2;
  HertzContacts light;
  light.near_skin = skin;
  light.compute(c, nl, period, kE, kD, wall);
  const ContactStats at_start = light.overlap_stats();
  const Cells start = c;
  std::mt19937_64 rng(8);
  for (const double reach : {0.5 * skin * 0.99, 0.0, 0.5 * skin * 1.5}) {
    move_mobile_cells(c, start, reach, rng);
    HertzContacts full;
    full.compute(c, nl, period, kE, kD, wall);
    const ContactStats want = full.overlap_stats();
    if (reach > 0) {
      EXPECT_NE(want.sum_overlap, at_start.sum_overlap) << "the overlaps did not change";
    }
    for (const int threads : {1, 2}) {
      omp_set_num_threads(threads);
      light.compute(start, nl, period, kE, kD, wall);  // marks again: the next pass gathers on `threads`
      const std::int64_t near_before = light.near_passes;
      light.forces_only = light.with_overlaps = true;
      const ContactStats got = light.compute(c, nl, period, kE, kD, wall);
      light.forces_only = light.with_overlaps = false;
      EXPECT_EQ(light.near_passes - near_before, 1) << reach;  // past half the skin after marking again
      EXPECT_EQ(got.max_overlap, full.compute(c, nl, period, kE, kD, wall).max_overlap) << reach;
      const ContactStats st = light.overlap_stats();
      EXPECT_EQ(st.sum_overlap, want.sum_overlap) << reach << " threads " << threads;
      EXPECT_EQ(st.max_overlap, want.max_overlap) << reach;
      EXPECT_EQ(st.contacts, want.contacts) << reach;
      for (std::size_t i = 0; i < c.size(); ++i) {
        if (c.frozen[i]) continue;
        ASSERT_EQ(light.max_overlap[i], full.max_overlap[i]) << i << " reach " << reach << " threads " << threads;
        ASSERT_EQ(light.fx[i], full.fx[i]) << i;
        ASSERT_EQ(light.torque[i], full.torque[i]) << i;
      }
    }
  }
  omp_set_num_threads(2);
  // A full pass afterwards reads its own overlaps again.
  light.compute(start, nl, period, kE, kD, wall);
  EXPECT_EQ(light.overlap_stats().sum_overlap, at_start.sum_overlap);
}

// A full pass on a list it has seen skips the cells without listed pairs (a large colony's
// frozen interior) and gives what a fresh pass gives, bit for bit: also after daughters' pairs
// (appended) reach such a cell, and after a refresh appends a moved cell's new pairs.
TEST(HertzContacts, FullPassSkippingCellsWithoutPairsMatchesAFreshPass) {
  const double box = 120;
  Cells c = random_packing(6000, box, 23);
  for (std::size_t i = 0; i < c.size(); ++i) c.frozen[i] = c.x[i] < 70 ? 1 : 0;  // a frozen block
  for (std::size_t i = 1; i < c.size(); i += 5)
    if (!c.frozen[i]) { c.length[i] = c.div_length[i] + 0.1; c.mass[i] = rod_area(c.length[i], kD); }
  NeighbourList nl;
  nl.build(c, 0.0, kD, 0.5);
  std::size_t idle = 0;
  for (std::size_t i = 0; i < c.size(); ++i) idle += nl.cell_start()[i + 1] == nl.cell_start()[i];
  ASSERT_GT(idle, 2000u);  // the frozen block's interior has no pairs
  HertzContacts reused;
  reused.compute(c, nl, 0.0, kE, kD, Wall{});  // the first pass on this list writes every cell
  auto expect_same_as_fresh = [&](const char* when) {
    reused.compute(c, nl, 0.0, kE, kD, Wall{});
    HertzContacts fresh;
    fresh.compute(c, nl, 0.0, kE, kD, Wall{});
    ASSERT_EQ(reused.fx.size(), c.size()) << when;
    for (std::size_t i = 0; i < c.size(); ++i) {
      ASSERT_EQ(reused.fx[i], fresh.fx[i]) << when << " " << i;
      ASSERT_EQ(reused.fy[i], fresh.fy[i]) << when << " " << i;
      ASSERT_EQ(reused.torque[i], fresh.torque[i]) << when << " " << i;
      ASSERT_EQ(reused.stiffness[i], fresh.stiffness[i]) << when << " " << i;
      ASSERT_EQ(reused.rotational_stiffness[i], fresh.rotational_stiffness[i]) << when << " " << i;
      ASSERT_EQ(reused.max_overlap[i], fresh.max_overlap[i]) << when << " " << i;
    }
  };
  expect_same_as_fresh("same pose");
  // Move a mobile cell onto a frozen cell that had no pairs, and let a refresh append the pairs
  // it has there. Then divisions, whose pairs are appended too.
  std::size_t target = c.size(), mover = c.size();
  for (std::size_t i = 0; i < c.size() && target == c.size(); ++i)
    if (c.frozen[i] && c.x[i] > 20 && c.x[i] < 50 && c.y[i] > 20 && c.y[i] < 100 &&
        nl.cell_start()[i + 1] == nl.cell_start()[i])
      target = i;
  for (std::size_t i = 0; i < c.size() && mover == c.size(); ++i)
    if (!c.frozen[i] && c.x[i] > 90 && c.length[i] < c.div_length[i]) mover = i;
  ASSERT_LT(target, c.size());
  ASSERT_LT(mover, c.size());
  c.x[mover] = c.x[target] + 0.6 * c.uy[target];
  c.y[mover] = c.y[target] - 0.6 * c.ux[target];
  c.ux[mover] = c.ux[target];
  c.uy[mover] = c.uy[target];
  double left = 0;
  const std::vector<std::uint32_t> also{static_cast<std::uint32_t>(mover)};
  ASSERT_TRUE(nl.refresh(c, 1e9, 64, left, &also));
  ASSERT_GT(nl.pairs(), nl.built_pairs());
  expect_same_as_fresh("after a refresh");
  EXPECT_GT(reused.max_overlap[target], 0.3);  // the moved cell presses on it
  PhysicsParams params;
  std::int64_t next_id = 100000;
  Growth growth;
  const auto div = growth.divide(c, params, 1, next_id);
  ASSERT_GT(div.size(), 100u);
  nl.add_daughters(div, c, std::vector<double>(div.size(), 0.0), 0.5 * 5.1 * params.division_angle_noise);
  expect_same_as_fresh("after divisions");
}

TEST(HertzContacts, ForceAndTorqueAreMinusEnergyGradient) {
  // Pairs in ordinary contact (0 < h < 0.3 d, axes outside the near-parallel blend, where the
  // closest-point pair is unique): force and torque must be -dU/dr and -dU/dtheta.
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> ang(0, 2 * std::numbers::pi), len(1.2, 4.4), u(-2.5, 2.5);
  int checked = 0;
  for (int trial = 0; trial < 20000 && checked < 200; ++trial) {
    Cells c;
    const double t0 = ang(rng), t1 = ang(rng), l0 = len(rng), l1 = len(rng);
    c.add(u(rng), u(rng), std::cos(t0), std::sin(t0), l0, rod_area(l0, kD), 5, 0);
    c.add(0, 0, std::cos(t1), std::sin(t1), l1, rod_area(l1, kD), 5, 1);
    if (std::pow(std::sin(t0 - t1), 2) < kParallelBlendSin2) continue;  // outside the near-parallel blend
    NeighbourList nl;
    nl.build(c, 0, kD, 0.3);
    HertzContacts hc;
    hc.compute(c, nl, 0, kE, kD, Wall{});
    const auto st = hc.overlap_stats();
    if (st.contacts != 1 || st.max_overlap < 0.01 || st.max_overlap > 0.3) continue;
    ++checked;
    const double eps = 1e-7;
    auto energy_moved = [&](double ddx, double ddy, double dth) {
      Cells q = c;
      q.x[0] += ddx; q.y[0] += ddy;
      const double ux = q.ux[0], uy = q.uy[0];
      q.ux[0] = std::cos(dth) * ux - std::sin(dth) * uy;
      q.uy[0] = std::sin(dth) * ux + std::cos(dth) * uy;
      return pair_energy(q, 0, 1);
    };
    const double gx = (energy_moved(eps, 0, 0) - energy_moved(-eps, 0, 0)) / (2 * eps);
    const double gy = (energy_moved(0, eps, 0) - energy_moved(0, -eps, 0)) / (2 * eps);
    const double gt = (energy_moved(0, 0, eps) - energy_moved(0, 0, -eps)) / (2 * eps);
    const double f = std::hypot(hc.fx[0], hc.fy[0]);
    EXPECT_NEAR(-gx, hc.fx[0], 1e-5 * f) << trial;
    EXPECT_NEAR(-gy, hc.fy[0], 1e-5 * f) << trial;
    EXPECT_NEAR(-gt, hc.torque[0], 1e-5 * f * l0) << trial;
  }
  EXPECT_GE(checked, 100);
}

TEST(HertzContacts, HeadOnPairMagnitude) {
  Cells c;
  c.add(0, 0, 1, 0, 3, rod_area(3, kD), 5, 0);
  c.add(0, 0.9, 1, 0, 3, rod_area(3, kD), 5, 1);  // parallel, overlap h = 0.1
  NeighbourList nl;
  nl.build(c, 0, kD, 0.3);
  HertzContacts hc;
  const auto st = hc.compute(c, nl, 0, kE, kD, Wall{});
  EXPECT_NEAR(st.max_overlap, 0.1, 1e-12);
  EXPECT_NEAR(hc.fy[1], kE * std::pow(0.1, 1.5), 1e-6);
  EXPECT_NEAR(hc.fy[0], -kE * std::pow(0.1, 1.5), 1e-6);
  EXPECT_NEAR(hc.torque[0], 0, 1e-6);  // parallel: contact at the middle of the overlap
}

TEST(HertzContacts, PeriodicImageIsSeen) {
  Cells c;
  c.add(0.2, 0, 0, 1, 2, rod_area(2, kD), 5, 0);
  c.add(19.5, 0, 0, 1, 2, rod_area(2, kD), 5, 1);  // 0.7 apart across the seam of a 20 um strip
  NeighbourList nl;
  nl.build(c, 20, kD, 0.3);
  HertzContacts hc;
  hc.compute(c, nl, 20, kE, kD, Wall{});
  const auto st = hc.overlap_stats();
  EXPECT_EQ(st.contacts, 1);
  EXPECT_GT(hc.fx[0], 0);  // pushed in +x, away from the image at -0.5
  EXPECT_NEAR(hc.fx[0], -hc.fx[1], 1e-9);
}

// AdaptiveSplit on a synthetic loop whose work per item is 1 on the first half of the range
// and 3 on the second: the boundaries settle where each thread's share takes the same time.
double synthetic_work(double a, double b) {
  auto cum = [](double x) { return x < 0.5 ? x : 0.5 + 3 * (x - 0.5); };
  return cum(b) - cum(a);
}

TEST(AdaptiveSplit, SettlesWhereEveryThreadIsBusyAsLong) {
  for (const std::size_t T : {2u, 3u}) {
    AdaptiveSplit s;
    EXPECT_DOUBLE_EQ(s.cut(1, T), 1.0 / T);  // equal shares before any timing
    for (int run = 0; run < 60; ++run) {
      std::vector<double> busy(T);
      for (std::size_t t = 0; t < T; ++t) busy[t] = synthetic_work(s.cut(t, T), s.cut(t + 1, T));
      s.update(busy.data(), T);
    }
    const double total = synthetic_work(0, 1);
    for (std::size_t t = 0; t < T; ++t)
      EXPECT_NEAR(synthetic_work(s.cut(t, T), s.cut(t + 1, T)), total / T, 1e-6 * total) << T << " " << t;
  }
  AdaptiveSplit two;
  two.update(std::vector<double>{1.0, 1.0}.data(), 2);
  EXPECT_DOUBLE_EQ(two.cut(1, 2), 0.5);
}

TEST(AdaptiveSplit, KeepsEveryThreadAShareAndIgnoresBadTimings) {
  AdaptiveSplit s;
  for (int run = 0; run < 40; ++run) s.update(std::vector<double>{1.0, 1e-9}.data(), 2);
  EXPECT_DOUBLE_EQ(s.cut(1, 2), 0.1);  // the first thread keeps a tenth however slow its share looks
  s.update(std::vector<double>{0.0, 1.0}.data(), 2);
  EXPECT_DOUBLE_EQ(s.cut(1, 2), 0.1);  // a zero time (a thread that did nothing measurable) is ignored
  s.update(std::vector<double>{std::nan(""), 1.0}.data(), 2);
  EXPECT_DOUBLE_EQ(s.cut(1, 2), 0.1);
  EXPECT_THROW(s.set({0.0, 0.6, 0.4, 1.0}), std::invalid_argument);
  EXPECT_THROW(s.set({0.0, -0.1, 1.0}), std::invalid_argument);
  EXPECT_THROW(s.set({0.1, 1.0}), std::invalid_argument);
  EXPECT_DOUBLE_EQ(s.cut(1, 2), 0.1);  // refused: unchanged
  s.update(std::vector<double>{1.0}.data(), 1);  // one thread: nothing to split
  EXPECT_DOUBLE_EQ(s.cut(1, 2), 0.1);
  EXPECT_DOUBLE_EQ(s.cut(1, 1), 1.0);
}

}  // namespace
}  // namespace colony
