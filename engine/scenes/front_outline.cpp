#include "engine/scenes/front_outline.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace colony {

FrontOutline::FrontOutline(Frame frame, double lo, double width, int n, bool periodic)
    : frame_(frame), lo_(lo), width_(width), periodic_(periodic), h_(std::max(1, n), kEmpty) {}

void FrontOutline::raise(int k, double v) { h_[k] = std::max(h_[k], v); }

template <class Put>
void FrontOutline::for_bins(double s0, double s1, Put&& put) {
  const int n = bins();
  const auto k0 = static_cast<long long>(std::floor((s0 - lo_) / width_));
  // The last bin whose inside the piece reaches (a piece ending on a bin's edge only touches it).
  auto k1 = s1 > s0 ? static_cast<long long>(std::ceil((s1 - lo_) / width_)) - 1 : k0;
  k1 = std::max(k1, k0);
  k1 = std::min(k1, k0 + n - 1);  // a piece as long as the period: every bin once
  for (long long k = k0; k <= k1; ++k) {
    const double a = std::max(s0, lo_ + static_cast<double>(k) * width_);
    const double b = std::min(s1, lo_ + static_cast<double>(k + 1) * width_);
    const long long idx = periodic_ ? ((k % n) + n) % n : std::clamp<long long>(k, 0, n - 1);
    put(static_cast<int>(idx), a, std::max(a, b));
  }
}

void FrontOutline::add_disk(double cx, double cy, double r) {
  if (frame_ == Frame::Cartesian) {
    for_bins(cx - r, cx + r, [&](int k, double a, double b) {
      const double s = std::clamp(cx, a, b) - cx;
      raise(k, cy + std::sqrt(std::max(0.0, r * r - s * s)));
    });
    return;
  }
  // Polar: along the ray at angle theta the disk reaches rho cos(dt) + sqrt(r^2 - rho^2 sin^2(dt)),
  // dt = theta - theta_c; largest at dt = 0 (rho + r), falling off on both sides.
  const double rho = std::hypot(cx, cy), tc = std::atan2(cy, cx);
  auto reach = [&](double theta) {
    const double dt = theta - tc, sn = rho * std::sin(dt);
    return rho * std::cos(dt) + std::sqrt(std::max(0.0, r * r - sn * sn));
  };
  if (rho <= r) {
    // The disk holds the origin: every angle; on an arc without the peak, the better end.
    for (int k = 0; k < bins(); ++k) {
      const double a = lo_ + k * width_, b = a + width_;
      raise(k, tc >= a && tc < b ? rho + r : std::max(reach(a), reach(b)));
    }
    return;
  }
  const double half = std::asin(r / rho);
  for_bins(tc - half, tc + half, [&](int k, double a, double b) { raise(k, reach(std::clamp(tc, a, b))); });
}

void FrontOutline::add_side(double ax, double ay, double bx, double by) {
  if (frame_ == Frame::Cartesian) {
    if (ax > bx) { std::swap(ax, bx); std::swap(ay, by); }
    const double dx = bx - ax;
    if (!(dx > 0)) return;  // an upright side: its ends lie on the end disks, which reach as far
    for_bins(ax, bx, [&](int k, double a, double b) {
      // y is linear in x along the side: its largest value is at an end of the clipped piece.
      raise(k, std::max(ay + (by - ay) * ((a - ax) / dx), ay + (by - ay) * ((b - ax) / dx)));
    });
    return;
  }
  double ta = std::atan2(ay, ax);
  double tb = ta + std::remainder(std::atan2(by, bx) - ta, 2 * std::numbers::pi);
  if (tb < ta) { std::swap(ax, bx); std::swap(ay, by); std::swap(ta, tb); }
  const double dx = bx - ax, dy = by - ay;
  const double ra = std::hypot(ax, ay), rb = std::hypot(bx, by);
  const double cross_ad = ax * dy - ay * dx;
  // A side along a ray from the origin: its ends lie on the end disks, which reach as far.
  if (std::fabs(cross_ad) <= 1e-12 * (ra + rb) * std::hypot(dx, dy)) return;
  // Where the ray at angle theta meets the side's line: A + t (B - A) with cross(., e) = 0.
  auto reach = [&](double theta) {
    if (theta <= ta) return ra;
    if (theta >= tb) return rb;
    const double ex = std::cos(theta), ey = std::sin(theta);
    const double t = -(ax * ey - ay * ex) / (dx * ey - dy * ex);
    return std::hypot(ax + t * dx, ay + t * dy);
  };
  for_bins(ta, tb, [&](int k, double a, double b) { raise(k, std::max(reach(a), reach(b))); });
}

void FrontOutline::add_capsule(double x, double y, double ux, double uy, double length, double d) {
  const double a = 0.5 * (length - d), r = 0.5 * d;
  const double x1 = x + a * ux, y1 = y + a * uy, x2 = x - a * ux, y2 = y - a * uy;
  add_disk(x1, y1, r);
  if (a <= 0) return;
  add_disk(x2, y2, r);
  const double nx = -uy * r, ny = ux * r;
  add_side(x1 + nx, y1 + ny, x2 + nx, y2 + ny);
  add_side(x1 - nx, y1 - ny, x2 - nx, y2 - ny);
}

void FrontOutline::merge(const FrontOutline& other) {
  for (int k = 0; k < bins(); ++k) h_[k] = std::max(h_[k], other.h_[k]);
}

}  // namespace colony
