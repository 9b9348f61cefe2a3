#include "results/picture.hpp"

#include <cairo-svg.h>
#include <cairo.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <memory>
#include <numbers>
#include <stdexcept>

namespace colony::results {

namespace {

struct Rgb {
  double r, g, b;
};

Rgb viridis(double t) {
  // Viridis at 9 points, linear in between.
  static const double c[9][3] = {{68, 1, 84},    {71, 44, 122},  {59, 81, 139},  {44, 113, 142}, {33, 144, 141},
                                 {39, 173, 129}, {92, 200, 99},  {170, 220, 50}, {253, 231, 37}};
  if (!std::isfinite(t)) t = 0;
  t = std::clamp(t, 0.0, 1.0) * 8;
  const int k = std::min(7, static_cast<int>(t));
  const double u = t - k;
  return {(c[k][0] * (1 - u) + c[k + 1][0] * u) / 255, (c[k][1] * (1 - u) + c[k + 1][1] * u) / 255,
          (c[k][2] * (1 - u) + c[k + 1][2] * u) / 255};
}

// The nutrient heat map: dark slate where eaten, pale where c = c0.
Rgb field_colour(double t) {
  t = std::clamp(t, 0.0, 1.0);
  const Rgb lo{0.10, 0.14, 0.22}, mid{0.30, 0.47, 0.66}, hi{0.93, 0.96, 0.99};
  const Rgb& a = t < 0.5 ? lo : mid;
  const Rgb& b = t < 0.5 ? mid : hi;
  const double u = t < 0.5 ? 2 * t : 2 * t - 1;
  return {a.r + (b.r - a.r) * u, a.g + (b.g - a.g) * u, a.b + (b.b - a.b) * u};
}

Rgb hsv(double h, double s, double v) {
  h = 6 * (h - std::floor(h));
  const int i = static_cast<int>(h) % 6;
  const double f = h - std::floor(h), p = v * (1 - s), q = v * (1 - s * f), t = v * (1 - s * (1 - f));
  switch (i) {
    case 0: return {v, t, p};
    case 1: return {q, v, p};
    case 2: return {p, v, t};
    case 3: return {p, q, v};
    case 4: return {t, p, v};
    default: return {v, p, q};
  }
}

double nice_length(double target) {
  const double e = std::pow(10.0, std::floor(std::log10(target)));
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * e >= target * 0.7) return m * e;
  return 10 * e;
}

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

std::string thousands(std::size_t n) {
  const std::string d = std::to_string(n);
  std::string s;
  for (std::size_t i = 0; i < d.size(); ++i) {
    if (i > 0 && (d.size() - i) % 3 == 0) s.push_back(',');
    s.push_back(d[i]);
  }
  return s;
}

constexpr int kTop = 30, kBottom = 46, kSide = 12;

struct Surface {
  cairo_surface_t* s = nullptr;
  std::string bytes;
  ImageFormat fmt;
  static cairo_status_t write(void* closure, const unsigned char* data, unsigned int length) {
    static_cast<std::string*>(closure)->append(reinterpret_cast<const char*>(data), length);
    return CAIRO_STATUS_SUCCESS;
  }
  Surface(ImageFormat f, int w, int h) : fmt(f) {
    s = f == ImageFormat::Svg ? cairo_svg_surface_create_for_stream(&Surface::write, &bytes, w, h)
                              : cairo_image_surface_create(CAIRO_FORMAT_RGB24, w, h);
    if (cairo_surface_status(s) != CAIRO_STATUS_SUCCESS) throw std::runtime_error("cairo: cannot create a surface");
  }
  std::string finish() {
    if (fmt == ImageFormat::Png) {
      if (cairo_surface_write_to_png_stream(s, &Surface::write, &bytes) != CAIRO_STATUS_SUCCESS)
        throw std::runtime_error("cairo: cannot write the PNG");
    } else {
      cairo_surface_finish(s);
    }
    return std::move(bytes);
  }
  ~Surface() { cairo_surface_destroy(s); }
};

void text(cairo_t* cr, double x, double y, const std::string& t, double size = 13, bool right = false) {
  cairo_select_font_face(cr, "sans-serif", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, size);
  cairo_text_extents_t e;
  cairo_text_extents(cr, t.c_str(), &e);
  cairo_move_to(cr, right ? x - e.x_advance : x, y);
  cairo_show_text(cr, t.c_str());
}

void set(cairo_t* cr, Rgb c) { cairo_set_source_rgb(cr, c.r, c.g, c.b); }

// The colour of cell i and the key that explains it.
struct Colouring {
  ColorBy by;
  double top = 1;  // of a continuous scale
  std::string label;
  std::size_t lineages = 0;
};

Colouring colouring(const RunInfo& info, const Snapshot& s, ColorBy by) {
  Colouring c{by, 1, "", 0};
  switch (by) {
    case ColorBy::Growth: {
      c.top = info.max_growth;
      if (!(c.top > 0))
        for (double g : s.growth_rate) c.top = std::max(c.top, g);
      c.label = "growth rate (1/h)";
      break;
    }
    case ColorBy::Nutrient: c.top = info.c0 > 0 ? info.c0 : 1; c.label = "nutrient at the cell (c)"; break;
    case ColorBy::Orientation: c.label = "axis angle (deg)"; break;
    case ColorBy::Frozen: c.label = ""; break;
    case ColorBy::Lineage: {
      std::vector<std::int64_t> l = s.lineage;
      std::sort(l.begin(), l.end());
      c.lineages = static_cast<std::size_t>(std::unique(l.begin(), l.end()) - l.begin());
      c.label = "colour: founding cell";
      break;
    }
  }
  return c;
}

double field_at(const Field2D& f, double x, double y, double fallback) {
  if (f.empty()) return fallback;
  const int i = static_cast<int>(std::floor((x - f.x0) / f.spacing)), j = static_cast<int>(std::floor((y - f.y0) / f.spacing));
  if (i < 0 || j < 0 || i >= f.nx || j >= f.ny) return fallback;
  return f.c[static_cast<std::size_t>(j) * f.nx + i];
}

Rgb cell_colour(const Colouring& k, const RunInfo& info, const Snapshot& s, std::size_t i) {
  switch (k.by) {
    case ColorBy::Growth:
      if (s.growth_rate.size() == s.cells()) return viridis(s.growth_rate[i] / k.top);
      return {0.55, 0.55, 0.55};  // a file without growth rates
    case ColorBy::Nutrient: {
      const double c = s.nutrient.size() == s.cells() ? s.nutrient[i]
                                                      : field_at(s.field, s.x[i], s.y.empty() ? 0 : s.y[i], info.c0);
      return viridis(c / k.top);
    }
    case ColorBy::Orientation: {
      double a = std::atan2(s.uy[i], s.ux[i]);
      if (a < 0) a += std::numbers::pi;
      return hsv(a / std::numbers::pi, 0.62, 0.92);  // cyclic: a rod has no head
    }
    case ColorBy::Frozen: return s.frozen[i] ? Rgb{0.60, 0.60, 0.62} : Rgb{0.90, 0.42, 0.12};
    case ColorBy::Lineage: {
      const std::int64_t l = s.lineage.size() == s.cells() ? s.lineage[i] : s.id[i];
      return hsv(0.61803398875 * static_cast<double>(l % 100003), 0.58, 0.93);
    }
  }
  return {0, 0, 0};
}

void draw_key(cairo_t* cr, const Colouring& k, double x, double y) {
  cairo_set_source_rgb(cr, 0.15, 0.15, 0.15);
  if (k.by == ColorBy::Frozen) {
    set(cr, {0.90, 0.42, 0.12});
    cairo_rectangle(cr, x - 150, y - 9, 12, 12);
    cairo_fill(cr);
    set(cr, {0.60, 0.60, 0.62});
    cairo_rectangle(cr, x - 70, y - 9, 12, 12);
    cairo_fill(cr);
    cairo_set_source_rgb(cr, 0.15, 0.15, 0.15);
    text(cr, x - 134, y + 2, "mobile", 12);
    text(cr, x - 54, y + 2, "frozen", 12);
    return;
  }
  if (k.by == ColorBy::Lineage) {
    text(cr, x, y + 2, k.label + " (" + std::to_string(k.lineages) + (k.lineages == 1 ? " lineage)" : " lineages)"), 12, true);
    return;
  }
  const double w = 150, h = 10;
  for (int p = 0; p < static_cast<int>(w); ++p) {
    const double t = (p + 0.5) / w;
    set(cr, k.by == ColorBy::Orientation ? hsv(t, 0.62, 0.92) : viridis(t));
    cairo_rectangle(cr, x - w + p, y - 16, 1.2, h);
    cairo_fill(cr);
  }
  cairo_set_source_rgb(cr, 0.15, 0.15, 0.15);
  const std::string hi = k.by == ColorBy::Orientation ? "180" : fmt(k.top >= 10 ? "%.0f" : "%.3g", k.top);
  text(cr, x - w, y + 8, "0", 11);
  text(cr, x, y + 8, hi, 11, true);
  text(cr, x - w - 8, y - 7, k.label, 12, true);
}

// ---- 2D scenes ---------------------------------------------------------------------------------

// Cells thinner than this many pixels are drawn as a raster of their coverage (render_2d).
constexpr double kRasterBelowPixels = 1.0;

std::string render_2d(const RunInfo& info, const Snapshot& s, const PictureOptions& opt, ImageFormat f) {
  const View v = opt.view ? *opt.view : fit_view(info, s);
  const int W = std::clamp(opt.width, 200, 4000);
  const int plot_w = W - 2 * kSide;
  const double scale = plot_w / v.width();
  const int plot_h = picture_height(info, v, W) - kTop - kBottom;
  const int H = plot_h + kTop + kBottom;
  Surface surf(f, W, H);
  cairo_t* cr = cairo_create(surf.s);
  cairo_set_source_rgb(cr, 1, 1, 1);
  cairo_paint(cr);
  auto px = [&](double x) { return kSide + (x - v.x_lo) * scale; };
  auto py = [&](double y) { return kTop + (v.y_hi - y) * scale; };

  cairo_save(cr);
  cairo_rectangle(cr, kSide, kTop, plot_w, plot_h);
  cairo_clip(cr);
  // Beneath: the nutrient. Around the field's window the strip and radial scenes hold c0 (ahead,
  // outside) and the strip 0 behind its window; vertical2d's agar is the window itself.
  const bool vertical = info.scene == "vertical2d";
  if (opt.field && !vertical) {
    set(cr, field_colour(1));
    cairo_paint(cr);
    if (info.scene == "strip2d" && !s.field.empty()) {
      set(cr, field_colour(0));
      cairo_rectangle(cr, kSide, py(s.field.y0), plot_w, plot_h + kTop);
      cairo_fill(cr);
    }
  }
  if (opt.field && !s.field.empty()) {
    const Field2D& fd = s.field;
    cairo_surface_t* img = cairo_image_surface_create(CAIRO_FORMAT_ARGB32, fd.nx, fd.ny);
    cairo_surface_flush(img);
    unsigned char* data = cairo_image_surface_get_data(img);
    const int stride = cairo_image_surface_get_stride(img);
    for (int j = 0; j < fd.ny; ++j) {
      auto* row = reinterpret_cast<std::uint32_t*>(data + static_cast<std::ptrdiff_t>(fd.ny - 1 - j) * stride);
      for (int i = 0; i < fd.nx; ++i) {
        const double c = fd.c[static_cast<std::size_t>(j) * fd.nx + i];
        if (!std::isfinite(c)) {
          row[i] = 0;  // transparent
          continue;
        }
        const Rgb col = field_colour(c / info.c0);
        row[i] = 0xff000000u | (static_cast<std::uint32_t>(std::lround(255 * col.r)) << 16) |
                 (static_cast<std::uint32_t>(std::lround(255 * col.g)) << 8) | static_cast<std::uint32_t>(std::lround(255 * col.b));
      }
    }
    cairo_surface_mark_dirty(img);
    cairo_save(cr);
    cairo_translate(cr, px(fd.x0), py(fd.y0 + fd.ny * fd.spacing));
    cairo_scale(cr, fd.spacing * scale, fd.spacing * scale);
    cairo_set_source_surface(cr, img, 0, 0);
    cairo_pattern_set_filter(cairo_get_source(cr), CAIRO_FILTER_GOOD);
    cairo_pattern_set_extend(cairo_get_source(cr), CAIRO_EXTEND_PAD);
    cairo_rectangle(cr, 0, 0, fd.nx, fd.ny);
    cairo_fill(cr);
    cairo_restore(cr);
    cairo_surface_destroy(img);
  }
  if (vertical) {  // the agar's surface
    cairo_set_source_rgb(cr, 0.35, 0.30, 0.22);
    cairo_set_line_width(cr, 1.0);
    cairo_move_to(cr, kSide, py(0));
    cairo_line_to(cr, kSide + plot_w, py(0));
    cairo_stroke(cr);
  }

  // The cells: capsules (a round-capped segment between the axis ends, as wide as d); or, where
  // a cell is thinner than a pixel (a colony of millions in one picture), each pixel gets the
  // mean colour of the cells over it, weighted by their area there, opaque where they cover half
  // of it or more (a packed colony, ~0.85, is solid colour, as its capsules would be) and fading
  // to 0.6 where they cover less: the same picture at that scale, in one pass (cairo's capsules
  // took ~7 us each: 1e5 cells in 0.71 s, bench_large_snapshot). 16 bytes of accumulator per
  // pixel (256 MB at the largest, 4000 x 4000).
  const Colouring key = colouring(info, s, opt.color);
  const double d = info.diameter, dpx = d * scale;
  const bool outline = dpx >= 5;
  cairo_set_line_cap(cr, CAIRO_LINE_CAP_ROUND);
  const double periods[3] = {-info.width, 0.0, info.width};
  if (dpx < kRasterBelowPixels) {
    std::vector<float> acc(static_cast<std::size_t>(plot_w) * plot_h * 4, 0.0f);  // r, g, b (area-weighted), area
    for (std::size_t i = 0; i < s.cells(); ++i) {
      const double a = 0.5 * (s.length[i] - d);
      const Rgb col = cell_colour(key, info, s, i);
      // Points along the axis at most half a pixel apart, each with its share of the area.
      const int n = 1 + static_cast<int>(std::ceil(4 * a * scale));
      const double area = (d * (s.length[i] - d) + 0.25 * std::numbers::pi * d * d) * scale * scale / n;
      for (int k = info.width > 0 ? 0 : 1; k < (info.width > 0 ? 3 : 2); ++k)
        for (int j = 0; j < n; ++j) {
          const double t = n == 1 ? 0.0 : -a + 2 * a * j / (n - 1);
          const double qx = px(s.x[i] + periods[k] + t * s.ux[i]) - kSide, qy = py(s.y[i] + t * s.uy[i]) - kTop;
          if (!(qx >= 0 && qx < plot_w && qy >= 0 && qy < plot_h)) continue;
          float* q = &acc[4 * (static_cast<std::size_t>(qy) * plot_w + static_cast<std::size_t>(qx))];
          q[0] += static_cast<float>(area * col.r);
          q[1] += static_cast<float>(area * col.g);
          q[2] += static_cast<float>(area * col.b);
          q[3] += static_cast<float>(area);
        }
    }
    cairo_surface_t* img = cairo_image_surface_create(CAIRO_FORMAT_ARGB32, plot_w, plot_h);
    cairo_surface_flush(img);
    unsigned char* data = cairo_image_surface_get_data(img);
    const int stride = cairo_image_surface_get_stride(img);
    for (int y = 0; y < plot_h; ++y) {
      auto* row = reinterpret_cast<std::uint32_t*>(data + static_cast<std::ptrdiff_t>(y) * stride);
      for (int x = 0; x < plot_w; ++x) {
        const float* q = &acc[4 * (static_cast<std::size_t>(y) * plot_w + x)];
        if (q[3] <= 0) { row[x] = 0; continue; }
        // At least 0.6: a lone cell a fraction of a pixel wide stays visible, as its capsule's
        // minimum line width kept it.
        const double alpha = std::min(1.0, std::max(0.6, 2.0 * static_cast<double>(q[3])));
        auto ch = [&](float v) { return static_cast<std::uint32_t>(std::lround(255 * alpha * std::clamp(v / q[3], 0.0f, 1.0f))); };
        row[x] = (static_cast<std::uint32_t>(std::lround(255 * alpha)) << 24) | (ch(q[0]) << 16) | (ch(q[1]) << 8) | ch(q[2]);
      }
    }
    cairo_surface_mark_dirty(img);
    cairo_set_source_surface(cr, img, kSide, kTop);
    cairo_paint(cr);
    cairo_surface_destroy(img);
  }
  for (std::size_t i = 0; dpx >= kRasterBelowPixels && i < s.cells(); ++i) {
    const double a = 0.5 * (s.length[i] - d);
    const double cx = s.x[i], cy = s.y[i];
    if (cy + a + d < v.y_lo || cy - a - d > v.y_hi) continue;
    const Rgb col = cell_colour(key, info, s, i);
    for (int k = info.width > 0 ? 0 : 1; k < (info.width > 0 ? 3 : 2); ++k) {
      const double x = cx + periods[k];
      if (x + a + d < v.x_lo || x - a - d > v.x_hi) continue;
      const double x0 = px(x - a * s.ux[i]), y0 = py(cy - a * s.uy[i]);
      const double x1 = px(x + a * s.ux[i]), y1 = py(cy + a * s.uy[i]);
      cairo_move_to(cr, x0, y0);
      cairo_line_to(cr, x1, y1);
      if (outline) {
        cairo_set_source_rgb(cr, 0.12, 0.12, 0.12);
        cairo_set_line_width(cr, dpx);
        cairo_stroke_preserve(cr);
        set(cr, col);
        cairo_set_line_width(cr, dpx - std::max(1.0, 0.12 * dpx));
        cairo_stroke(cr);
      } else {
        set(cr, col);
        cairo_set_line_width(cr, std::max(dpx, 0.7));
        cairo_stroke(cr);
      }
    }
  }
  cairo_restore(cr);
  cairo_set_source_rgb(cr, 0.6, 0.6, 0.6);
  cairo_set_line_width(cr, 1);
  cairo_rectangle(cr, kSide + 0.5, kTop + 0.5, plot_w - 1, plot_h - 1);
  cairo_stroke(cr);

  // Title, scale bar, key.
  cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
  text(cr, kSide, 20, info.scene + "   t = " + fmt("%.3f", s.time) + " h   " + thousands(s.cells()) + " cells", 14);
  text(cr, W - kSide, 20, "frame " + std::to_string(s.index), 12, true);
  const double bar = nice_length(v.width() / 5);
  const double y_bar = kTop + plot_h + 20;
  cairo_set_line_width(cr, 3);
  cairo_set_line_cap(cr, CAIRO_LINE_CAP_BUTT);
  cairo_move_to(cr, kSide, y_bar);
  cairo_line_to(cr, kSide + bar * scale, y_bar);
  cairo_stroke(cr);
  text(cr, kSide + bar * scale + 8, y_bar + 5, fmt(bar >= 1 ? "%.0f um" : "%.2g um", bar), 12);
  draw_key(cr, key, W - kSide, y_bar + 8);
  cairo_destroy(cr);
  return surf.finish();
}

// ---- 1D scenes ----------------------------------------------------------------------------------

std::vector<double> ticks(double lo, double hi) {
  const double step = nice_length((hi - lo) / 4);
  std::vector<double> t;
  for (double x = std::ceil(lo / step) * step; x <= hi + 1e-9 * step; x += step) t.push_back(x);
  return t;
}

std::string tick_label(double v) {
  if (v == 0) return "0";
  const double a = std::fabs(v);
  return fmt(a >= 1e4 || a < 1e-2 ? "%.1e" : a >= 10 ? "%.0f" : "%.3g", v);
}

std::string render_1d(const RunInfo& info, const Snapshot& s, const PictureOptions& opt, ImageFormat f) {
  static const std::vector<std::pair<std::string, std::string>> names = {
      {"c", "nutrient c"}, {"rho", "biomass density rho"}, {"v", "velocity v (um/h)"}, {"p", "pressure p (Pa)"}};
  std::vector<std::pair<std::string, std::string>> shown;
  for (const auto& n : names)
    if (s.profiles.count(n.first) && !s.profiles.at(n.first).v.empty()) shown.push_back(n);
  const bool cells = info.dimension == 1 && s.cells() > 0;
  const int W = std::clamp(opt.width, 200, 4000);
  const int panel_h = 150, cells_h = cells ? 60 : 0, left = 70, right = 20;
  const int H = kTop + cells_h + static_cast<int>(shown.size()) * (panel_h + 26) + 40;
  // x range: the profiles' grid (the cells lie inside it).
  double x_hi = 0;
  for (const auto& n : shown) {
    const Profile1D& p = s.profiles.at(n.first);
    x_hi = std::max(x_hi, p.spacing * static_cast<double>(p.v.size()));
  }
  for (std::size_t i = 0; i < s.cells(); ++i) x_hi = std::max(x_hi, s.x[i] + 0.5 * s.length[i]);
  if (!(x_hi > 0)) x_hi = 1;
  const double plot_w = W - left - right;
  auto px = [&](double x) { return left + x / x_hi * plot_w; };
  Surface surf(f, W, H);
  cairo_t* cr = cairo_create(surf.s);
  cairo_set_source_rgb(cr, 1, 1, 1);
  cairo_paint(cr);
  cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
  std::string title = info.scene + "   t = " + fmt("%.3f", s.time) + " h";
  if (cells) title += "   " + thousands(s.cells()) + " cells";
  text(cr, 12, 20, title, 14);
  double y = kTop;
  if (cells) {
    const Colouring key = colouring(info, s, opt.color);
    const double mid = y + 24, thick = 14;
    cairo_set_line_cap(cr, CAIRO_LINE_CAP_ROUND);
    cairo_set_line_width(cr, thick);
    for (std::size_t i = 0; i < s.cells(); ++i) {
      const double a = std::max(0.0, 0.5 * s.length[i] - 0.5 * info.diameter);
      set(cr, cell_colour(key, info, s, i));
      cairo_move_to(cr, px(s.x[i] - a), mid);
      cairo_line_to(cr, px(s.x[i] + a) + 0.01, mid);
      cairo_stroke(cr);
    }
    cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
    text(cr, left, mid + 28, "cells (" + key.label + ")", 11);
    y += cells_h;
  }
  for (const auto& [name, label] : shown) {
    const Profile1D& p = s.profiles.at(name);
    double lo = 0, hi = 0;
    for (double v : p.v)
      if (std::isfinite(v)) { lo = std::min(lo, v); hi = std::max(hi, v); }
    if (hi - lo <= 0) hi = lo + 1;
    const double top = y + 10, bottom = y + panel_h;
    auto py = [&](double v) { return bottom - (v - lo) / (hi - lo) * (bottom - top); };
    cairo_set_source_rgb(cr, 0.55, 0.55, 0.55);
    cairo_set_line_width(cr, 1);
    cairo_rectangle(cr, left + 0.5, top + 0.5, plot_w, bottom - top);
    cairo_stroke(cr);
    cairo_set_source_rgb(cr, 0.2, 0.2, 0.2);
    for (double t : ticks(lo, hi)) {
      cairo_move_to(cr, left - 4, py(t));
      cairo_line_to(cr, left, py(t));
      cairo_stroke(cr);
      text(cr, left - 6, py(t) + 4, tick_label(t), 10, true);
    }
    for (double t : ticks(0, x_hi)) {
      cairo_move_to(cr, px(t), bottom);
      cairo_line_to(cr, px(t), bottom + 4);
      cairo_stroke(cr);
      text(cr, px(t) - 8, bottom + 15, tick_label(t), 10);
    }
    cairo_set_source_rgb(cr, 0.13, 0.35, 0.62);
    cairo_set_line_width(cr, 1.6);
    bool pen = false;
    for (std::size_t i = 0; i < p.v.size(); ++i) {
      if (!std::isfinite(p.v[i])) { pen = false; continue; }
      const double x = px((i + 0.5) * p.spacing), yy = py(p.v[i]);
      if (pen) cairo_line_to(cr, x, yy);
      else cairo_move_to(cr, x, yy);
      pen = true;
    }
    cairo_stroke(cr);
    cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
    text(cr, left + 8, top + 16, label, 12);
    y += panel_h + 26;
  }
  cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
  text(cr, left + plot_w, H - 10, "x (um)", 12, true);
  cairo_destroy(cr);
  return surf.finish();
}

}  // namespace

bool parse_color(const std::string& name, ColorBy& out) {
  static const std::pair<const char*, ColorBy> all[] = {{"growth", ColorBy::Growth},
                                                        {"nutrient", ColorBy::Nutrient},
                                                        {"orientation", ColorBy::Orientation},
                                                        {"frozen", ColorBy::Frozen},
                                                        {"lineage", ColorBy::Lineage}};
  for (const auto& [n, c] : all)
    if (name == n) {
      out = c;
      return true;
    }
  return false;
}

const std::vector<std::string>& color_names() {
  static const std::vector<std::string> n = {"growth", "nutrient", "orientation", "frozen", "lineage"};
  return n;
}

View fit_view(const RunInfo& info, const Snapshot& s) {
  const double d = info.diameter;
  double x_lo = std::numeric_limits<double>::infinity(), x_hi = -x_lo, y_lo = x_lo, y_hi = -x_lo;
  for (std::size_t i = 0; i < s.cells(); ++i) {
    const double a = 0.5 * (s.length[i] - d), y = s.y.empty() ? 0 : s.y[i];
    x_lo = std::min(x_lo, s.x[i] - std::fabs(a * s.ux[i]) - d);
    x_hi = std::max(x_hi, s.x[i] + std::fabs(a * s.ux[i]) + d);
    y_lo = std::min(y_lo, y - std::fabs(a * s.uy[i]) - d);
    y_hi = std::max(y_hi, y + std::fabs(a * s.uy[i]) + d);
  }
  if (!(x_hi > x_lo)) { x_lo = -10 * d; x_hi = 10 * d; y_lo = -10 * d; y_hi = 10 * d; }
  View v;
  if (info.scene == "strip2d" && info.width > 0) {
    // The strip's width across; along y the front region, the front near the top with room for
    // the nutrient ahead of it.
    v.x_lo = 0;
    v.x_hi = info.width;
    // At most 1.5 widths tall (a movie gives every frame its largest height).
    v.y_hi = y_hi + 0.15 * info.width;
    v.y_lo = std::max(std::min(0.0, y_lo), v.y_hi - 1.5 * info.width);
    return v;
  }
  if (info.scene == "vertical2d") {
    const double m = 0.06 * (x_hi - x_lo) + 2 * d;
    v.x_lo = x_lo - m;
    v.x_hi = x_hi + m;
    v.y_hi = y_hi + m;
    // Some of the agar beneath: a quarter of the width, or the field's depth if shallower.
    double depth = 0.25 * v.width();
    if (!s.field.empty()) depth = std::min(depth, -s.field.y0);
    v.y_lo = -std::max(depth, 2 * d);
    return v;
  }
  const double m = 0.05 * std::max(x_hi - x_lo, y_hi - y_lo) + 2 * d;
  v.x_lo = x_lo - m;
  v.x_hi = x_hi + m;
  v.y_lo = y_lo - m;
  v.y_hi = y_hi + m;
  return v;
}

View union_view(const std::vector<View>& views) {
  if (views.empty()) return {};
  View u = views[0];
  for (const View& v : views) {
    u.x_lo = std::min(u.x_lo, v.x_lo);
    u.x_hi = std::max(u.x_hi, v.x_hi);
    u.y_lo = std::min(u.y_lo, v.y_lo);
    u.y_hi = std::max(u.y_hi, v.y_hi);
  }
  return u;
}

int picture_height(const RunInfo& info, const View& v, int width) {
  if (info.dimension != 2) return 0;
  const int W = std::clamp(width, 200, 4000);
  const double plot_w = W - 2 * kSide;
  const int plot_h = std::clamp(static_cast<int>(std::lround(plot_w * v.height() / v.width())), 40, 4 * W);
  return plot_h + kTop + kBottom;
}

std::string render(const RunInfo& info, const Snapshot& s, const PictureOptions& opt, ImageFormat fmt) {
  return info.dimension == 2 ? render_2d(info, s, opt, fmt) : render_1d(info, s, opt, fmt);
}

}  // namespace colony::results
