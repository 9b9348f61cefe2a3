#include "validation/chart.hpp"

#include <cairo.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace colony::validation {

namespace {

const std::array<const char*, 8> kPalette = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd",
                                             "#ff7f0e", "#17becf", "#8c564b", "#7f7f7f"};

std::string esc(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '<') o += "&lt;";
    else if (c == '>') o += "&gt;";
    else if (c == '&') o += "&amp;";
    else o += c;
  }
  return o;
}

std::string num(double v) {
  char b[32];
  if (v != 0 && (std::fabs(v) >= 1e5 || std::fabs(v) < 1e-3)) std::snprintf(b, sizeof b, "%.0e", v);
  else std::snprintf(b, sizeof b, "%g", v);
  return b;
}

// Tick positions: decades on a log axis, 1-2-5 steps on a linear one.
std::vector<double> ticks(double lo, double hi, bool log) {
  std::vector<double> t;
  if (log) {
    for (double e = std::floor(std::log10(lo)); e <= std::ceil(std::log10(hi)); ++e) {
      const double v = std::pow(10.0, e);
      if (v >= lo * (1 - 1e-9) && v <= hi * (1 + 1e-9)) t.push_back(v);
    }
    if (t.size() < 2) {  // less than a decade: 1-2-5 within it
      t.clear();
      for (double e = std::floor(std::log10(lo)); e <= std::ceil(std::log10(hi)); ++e)
        for (double m : {1.0, 2.0, 5.0}) {
          const double v = m * std::pow(10.0, e);
          if (v >= lo * (1 - 1e-9) && v <= hi * (1 + 1e-9)) t.push_back(v);
        }
    }
    return t;
  }
  const double span = hi - lo;
  double step = std::pow(10.0, std::floor(std::log10(span / 5)));
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (span / (m * step) <= 6) { step *= m; break; }
  for (double v = std::ceil(lo / step) * step; v <= hi + 1e-9 * span; v += step) t.push_back(std::fabs(v) < 1e-12 * span ? 0 : v);
  return t;
}

}  // namespace

void Chart::write_svg(const std::string& path) const {
  const double W = 640, H = 420, L = 78, R = 20, T = 36, B = 56;
  double xlo = 1e300, xhi = -1e300, ylo = 1e300, yhi = -1e300;
  for (const Series& s : series_)
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      const double e = s.yerr.empty() ? 0 : s.yerr[i];
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      if (logx_ && s.x[i] <= 0) continue;
      xlo = std::min(xlo, s.x[i]); xhi = std::max(xhi, s.x[i]);
      const double a = s.y[i] - e, b = s.y[i] + e;
      if (!logy_ || a > 0) ylo = std::min(ylo, a);
      if (!logy_ || s.y[i] > 0) ylo = std::min(ylo, logy_ ? s.y[i] : a);
      yhi = std::max(yhi, b);
    }
  if (xlo > xhi) { xlo = 0; xhi = 1; }
  if (ylo > yhi) { ylo = 0; yhi = 1; }
  auto pad = [](double& lo, double& hi, bool log) {
    if (log) { lo /= 1.25; hi *= 1.25; return; }
    const double s = hi > lo ? hi - lo : std::max(std::fabs(hi), 1.0);
    lo -= 0.05 * s; hi += 0.05 * s;
  };
  pad(xlo, xhi, logx_);
  pad(ylo, yhi, logy_);
  auto fx = [&](double x) {
    const double u = logx_ ? (std::log(x) - std::log(xlo)) / (std::log(xhi) - std::log(xlo)) : (x - xlo) / (xhi - xlo);
    return L + u * (W - L - R);
  };
  auto fy = [&](double y) {
    const double u = logy_ ? (std::log(y) - std::log(ylo)) / (std::log(yhi) - std::log(ylo)) : (y - ylo) / (yhi - ylo);
    return H - B - u * (H - T - B);
  };
  std::ostringstream o;
  o << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << W << "\" height=\"" << H << "\" viewBox=\"0 0 " << W << " " << H
    << "\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  o << "<text x=\"" << W / 2 << "\" y=\"20\" text-anchor=\"middle\" font-size=\"14\">" << esc(title_) << "</text>\n";
  o << "<rect x=\"" << L << "\" y=\"" << T << "\" width=\"" << W - L - R << "\" height=\"" << H - T - B
    << "\" fill=\"none\" stroke=\"black\"/>\n";
  for (double t : ticks(xlo, xhi, logx_)) {
    const double X = fx(t);
    o << "<line x1=\"" << X << "\" y1=\"" << T << "\" x2=\"" << X << "\" y2=\"" << H - B << "\" stroke=\"#e0e0e0\"/>\n";
    o << "<text x=\"" << X << "\" y=\"" << H - B + 16 << "\" text-anchor=\"middle\">" << num(t) << "</text>\n";
  }
  for (double t : ticks(ylo, yhi, logy_)) {
    const double Y = fy(t);
    o << "<line x1=\"" << L << "\" y1=\"" << Y << "\" x2=\"" << W - R << "\" y2=\"" << Y << "\" stroke=\"#e0e0e0\"/>\n";
    o << "<text x=\"" << L - 6 << "\" y=\"" << Y + 4 << "\" text-anchor=\"end\">" << num(t) << "</text>\n";
  }
  o << "<text x=\"" << (L + W - R) / 2 << "\" y=\"" << H - 14 << "\" text-anchor=\"middle\">" << esc(xlabel_) << "</text>\n";
  o << "<text transform=\"translate(16," << (T + H - B) / 2 << ") rotate(-90)\" text-anchor=\"middle\">" << esc(ylabel_) << "</text>\n";
  int next = 0;
  double ly = T + 16;
  for (const Series& s : series_) {
    const std::string c = kPalette[(s.colour >= 0 ? s.colour : next++) % kPalette.size()];
    auto ok = [&](std::size_t i) {
      return std::isfinite(s.x[i]) && std::isfinite(s.y[i]) && (!logx_ || s.x[i] > 0) && (!logy_ || s.y[i] > 0);
    };
    if (s.line && s.x.size() > 1) {
      o << "<polyline fill=\"none\" stroke=\"" << c << "\" stroke-width=\"1.6\"" << (s.dashed ? " stroke-dasharray=\"6,4\"" : "") << " points=\"";
      for (std::size_t i = 0; i < s.x.size(); ++i)
        if (ok(i)) o << fx(s.x[i]) << "," << fy(s.y[i]) << " ";
      o << "\"/>\n";
    }
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (!ok(i)) continue;
      if (!s.yerr.empty() && s.yerr[i] > 0) {
        const double a = logy_ ? std::max(s.y[i] - s.yerr[i], ylo) : s.y[i] - s.yerr[i];
        o << "<line x1=\"" << fx(s.x[i]) << "\" y1=\"" << fy(a) << "\" x2=\"" << fx(s.x[i]) << "\" y2=\"" << fy(s.y[i] + s.yerr[i])
          << "\" stroke=\"" << c << "\"/>\n";
      }
      if (s.points) o << "<circle cx=\"" << fx(s.x[i]) << "\" cy=\"" << fy(s.y[i]) << "\" r=\"3\" fill=\"" << c << "\"/>\n";
    }
    o << "<line x1=\"" << L + 10 << "\" y1=\"" << ly << "\" x2=\"" << L + 30 << "\" y2=\"" << ly << "\" stroke=\"" << c
      << "\" stroke-width=\"2\"" << (s.dashed ? " stroke-dasharray=\"6,4\"" : "") << "/>\n";
    o << "<text x=\"" << L + 36 << "\" y=\"" << ly + 4 << "\">" << esc(s.name) << "</text>\n";
    ly += 16;
  }
  o << "</svg>\n";
  std::ofstream f(path);
  f << o.str();
  if (!f) throw std::runtime_error("cannot write " + path);
}

Picture::Picture(int width, int height, std::uint32_t bg) : w_(width), h_(height) {
  auto* surface = cairo_image_surface_create(CAIRO_FORMAT_RGB24, width, height);
  auto* cr = cairo_create(surface);
  cairo_set_source_rgb(cr, (bg >> 16) / 255.0, ((bg >> 8) & 0xff) / 255.0, (bg & 0xff) / 255.0);
  cairo_paint(cr);
  cairo_set_line_cap(cr, CAIRO_LINE_CAP_ROUND);
  surface_ = surface;
  cr_ = cr;
}

Picture::~Picture() {
  cairo_destroy(static_cast<cairo_t*>(cr_));
  cairo_surface_destroy(static_cast<cairo_surface_t*>(surface_));
}

void Picture::capsule(double x0, double y0, double x1, double y1, double r, std::uint32_t c) {
  auto* cr = static_cast<cairo_t*>(cr_);
  cairo_set_source_rgb(cr, (c >> 16) / 255.0, ((c >> 8) & 0xff) / 255.0, (c & 0xff) / 255.0);
  cairo_set_line_width(cr, 2 * r);
  cairo_move_to(cr, x0, y0);
  cairo_line_to(cr, x1, y1);
  cairo_stroke(cr);
}

void Picture::pixel(int i, int j, std::uint32_t c) {
  if (i < 0 || j < 0 || i >= w_ || j >= h_) return;
  auto* s = static_cast<cairo_surface_t*>(surface_);
  cairo_surface_flush(s);
  auto* row = reinterpret_cast<std::uint32_t*>(cairo_image_surface_get_data(s) + j * cairo_image_surface_get_stride(s));
  row[i] = c & 0xffffff;
  cairo_surface_mark_dirty_rectangle(s, i, j, 1, 1);
}

void Picture::write_png(const std::string& path) const {
  if (cairo_surface_write_to_png(static_cast<cairo_surface_t*>(surface_), path.c_str()) != CAIRO_STATUS_SUCCESS)
    throw std::runtime_error("cannot write " + path);
}

std::uint32_t colour_map(double t) {
  // Viridis sampled at 5 points, linear in between.
  static const double c[5][3] = {{68, 1, 84}, {59, 82, 139}, {33, 145, 140}, {94, 201, 98}, {253, 231, 37}};
  t = std::clamp(t, 0.0, 1.0) * 4;
  const int k = std::min(3, static_cast<int>(t));
  const double u = t - k;
  std::uint32_t out = 0;
  for (int ch = 0; ch < 3; ++ch) out = (out << 8) | static_cast<std::uint32_t>(std::lround(c[k][ch] * (1 - u) + c[k + 1][ch] * u));
  return out;
}

}  // namespace colony::validation
