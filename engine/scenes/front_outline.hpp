// The front profile from each cell's whole outline: every bin a capsule covers gets the highest
// point of the capsule inside that bin (MODEL.md: "the largest y reached by any cell").
//
// Used by every 2D agent scene, in one of two frames:
//   Cartesian: bins along s = x, height y (strip2d across its periodic width; vertical2d
//              across the footprint, z being the engine's y);
//   Polar:     bins along s = the angle around the origin, height the radius (radial2d).
// A capsule is the union of its two end disks and the rectangle between them, and the
// rectangle's far edge is one of its two long sides (its short sides are diameters of the
// disks), so the capsule's outline within a bin is the best of four pieces: two disks, two
// sides. In both frames a disk's height is unimodal in s (its peak where s points at the
// centre) and a side's height along the side is monotone or convex in its parameter (linear
// in the Cartesian frame; the distance to the origin along a line is convex, and the angle is
// monotone along a line that misses the origin), so each piece's maximum over a bin is found
// exactly: at the clamped peak for a disk, at the ends of the clipped piece for a side. Bins
// take maxima, so a profile does not depend on the order in which cells are added.
#pragma once

#include <limits>
#include <vector>

namespace colony {

class FrontOutline {
 public:
  enum class Frame { Cartesian, Polar };

  // n bins of width `width` starting at s = lo. periodic: s wraps with period n * width (the
  // strip's width, 2 pi); otherwise a piece outside [lo, lo + n width) goes to the end bin.
  FrontOutline(Frame frame, double lo, double width, int n, bool periodic);

  // A rod: centre (x, y), unit axis (ux, uy), tip-to-tip length, diameter d.
  void add_capsule(double x, double y, double ux, double uy, double length, double d);
  // Bin-wise maximum with another profile of the same bins (per-thread profiles).
  void merge(const FrontOutline& other);

  static constexpr double kEmpty = -std::numeric_limits<double>::infinity();
  const std::vector<double>& heights() const { return h_; }  // kEmpty where no cell reaches
  int bins() const { return static_cast<int>(h_.size()); }
  // The centre of bin k along s (um, or rad in the polar frame).
  double centre(int k) const { return lo_ + (k + 0.5) * width_; }

 private:
  void add_disk(double cx, double cy, double r);
  void add_side(double ax, double ay, double bx, double by);
  // Calls put(k, s_a, s_b) for each bin k meeting [s0, s1] (unwrapped s) with the part of the
  // interval inside it.
  template <class Put>
  void for_bins(double s0, double s1, Put&& put);
  void raise(int k, double v);

  Frame frame_;
  double lo_, width_;
  bool periodic_;
  std::vector<double> h_;
};

}  // namespace colony
