// Charts and pictures for the validation report: line/point charts with error bars as SVG text,
// colony pictures as PNG drawn with cairo (antialiased capsules; cairo writes the PNG).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace colony::validation {

struct Series {
  std::string name;
  std::vector<double> x, y, yerr;  // yerr empty: no error bars
  bool line = true, points = true, dashed = false;
  int colour = -1;  // -1: next in the palette
};

class Chart {
 public:
  Chart(std::string title, std::string xlabel, std::string ylabel, bool logx = false, bool logy = false)
      : title_(std::move(title)), xlabel_(std::move(xlabel)), ylabel_(std::move(ylabel)), logx_(logx), logy_(logy) {}
  Chart& add(Series s) { series_.push_back(std::move(s)); return *this; }
  // Writes the chart; throws std::runtime_error if the file cannot be written.
  void write_svg(const std::string& path) const;

 private:
  std::string title_, xlabel_, ylabel_;
  bool logx_, logy_;
  std::vector<Series> series_;
};

// An RGB raster (a cairo image surface) with capsule drawing, written as PNG.
class Picture {
 public:
  Picture(int width, int height, std::uint32_t background = 0xffffff);
  ~Picture();
  Picture(const Picture&) = delete;
  Picture& operator=(const Picture&) = delete;
  // A rod (capsule) from (x0, y0) to (x1, y1) of radius r, in pixels, antialiased.
  void capsule(double x0, double y0, double x1, double y1, double r, std::uint32_t rgb);
  // One pixel (heat maps beneath the rods).
  void pixel(int i, int j, std::uint32_t rgb);
  void write_png(const std::string& path) const;
  int width() const { return w_; }
  int height() const { return h_; }

 private:
  int w_, h_;
  void* surface_ = nullptr;  // cairo_surface_t
  void* cr_ = nullptr;       // cairo_t
};

// A perceptually ordered colour map (viridis-like) for t in [0, 1].
std::uint32_t colour_map(double t);

}  // namespace colony::validation
