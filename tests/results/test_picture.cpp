// Pictures of hand-made snapshots whose pixels are known: a cell's colour is its quantity on the
// colour scale, the field lies beneath, the picture has the size it says.
#include <gtest/gtest.h>

#include <cairo.h>

#include <cmath>
#include <cstdint>
#include <string>

#include "results/picture.hpp"

namespace colony::results {
namespace {

struct Decoded {
  cairo_surface_t* s = nullptr;
  explicit Decoded(const std::string& png) {
    struct Reader {
      const std::string* data;
      std::size_t at = 0;
    } r{&png};
    s = cairo_image_surface_create_from_png_stream(
        [](void* c, unsigned char* out, unsigned int n) {
          auto* rd = static_cast<Reader*>(c);
          if (rd->at + n > rd->data->size()) return CAIRO_STATUS_READ_ERROR;
          std::copy_n(rd->data->data() + rd->at, n, out);
          rd->at += n;
          return CAIRO_STATUS_SUCCESS;
        },
        &r);
  }
  ~Decoded() { cairo_surface_destroy(s); }
  int width() const { return cairo_image_surface_get_width(s); }
  int height() const { return cairo_image_surface_get_height(s); }
  std::uint32_t at(int x, int y) const {
    const auto* row = reinterpret_cast<const std::uint32_t*>(cairo_image_surface_get_data(s) +
                                                              y * cairo_image_surface_get_stride(s));
    return row[x] & 0xffffff;
  }
};

int channel(std::uint32_t c, int k) { return static_cast<int>((c >> (16 - 8 * k)) & 0xff); }

// A strip of width 40 um with one flat rod of length 6 at (20, 10), and a uniform field.
Snapshot one_rod(double rate, bool frozen) {
  Snapshot s;
  s.x = {20};
  s.y = {10};
  s.ux = {1};
  s.uy = {0};
  s.length = {6};
  s.id = {7};
  s.lineage = {3};
  s.frozen = {static_cast<std::uint8_t>(frozen)};
  s.growth_rate = {rate};
  s.nutrient = {0.25};
  s.field.nx = 40;
  s.field.ny = 30;
  s.field.spacing = 1;
  s.field.c.assign(40 * 30, 0.5);
  return s;
}

// A 2D scene's run info: d = 1 um, c0 = 1, growth rates up to 8 / h; width: a strip's.
RunInfo info_for(const char* scene, double width) {
  RunInfo i;
  i.scene = scene;
  i.dimension = 2;
  i.width = width;
  i.diameter = 1;
  i.c0 = 1;
  i.max_growth = 8;
  return i;
}

RunInfo strip_info() { return info_for("strip2d", 40); }

// The pixel at world point (x, y) for the fitted view (the point must be in view).
std::pair<int, int> pixel_of(const RunInfo& info, const Snapshot& s, int width, double x, double y) {
  const View v = fit_view(info, s);
  EXPECT_TRUE(x > v.x_lo && x < v.x_hi && y > v.y_lo && y < v.y_hi) << x << ", " << y << " is not in view";
  const double scale = (width - 24.0) / v.width();
  return {static_cast<int>(12 + (x - v.x_lo) * scale), static_cast<int>(30 + (v.y_hi - y) * scale)};
}

TEST(Picture, ACellTakesItsGrowthRateOnTheColourScale) {
  const RunInfo info = strip_info();
  PictureOptions opt;
  opt.width = 600;
  // Growth rate 0 and the maximum: the two ends of viridis (68,1,84) and (253,231,37).
  for (double rate : {0.0, 8.0}) {
    const Snapshot s = one_rod(rate, false);
    const Decoded d(render(info, s, opt, ImageFormat::Png));
    const View v = fit_view(info, s);
    ASSERT_EQ(d.width(), 600);
    EXPECT_EQ(d.height(), picture_height(info, v, 600));
    const auto [px, py] = pixel_of(info, s, 600, 20, 10);
    const std::uint32_t c = d.at(px, py);
    const int want[3] = {rate == 0 ? 68 : 253, rate == 0 ? 1 : 231, rate == 0 ? 84 : 37};
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(channel(c, k), want[k], 2) << "rate " << rate << " channel " << k;
  }
}

TEST(Picture, FrozenAndMobileCellsDifferAndTheFieldLiesBeneath) {
  const RunInfo info = strip_info();
  PictureOptions opt;
  opt.width = 600;
  opt.color = ColorBy::Frozen;
  const Snapshot mobile = one_rod(1, false), frozen = one_rod(1, true);
  const Decoded a(render(info, mobile, opt, ImageFormat::Png)), b(render(info, frozen, opt, ImageFormat::Png));
  const auto [px, py] = pixel_of(info, mobile, 600, 20, 10);
  EXPECT_NE(a.at(px, py), b.at(px, py));
  // Away from the cell: the field's colour for c / c0 = 0.5, the same in both pictures.
  const auto [qx, qy] = pixel_of(info, mobile, 600, 5, 14);
  EXPECT_EQ(a.at(qx, qy), b.at(qx, qy));
  const auto [rx, ry] = pixel_of(info, mobile, 600, 35, 3);  // also inside the field
  EXPECT_EQ(a.at(qx, qy), a.at(rx, ry));
  // Without the field the background is white.
  opt.field = false;
  const Decoded c(render(info, mobile, opt, ImageFormat::Png));
  EXPECT_EQ(c.at(qx, qy), 0xffffffu);
}

TEST(Picture, ARodOverThePeriodicEdgeIsDrawnOnBothSides) {
  const RunInfo info = strip_info();
  Snapshot s = one_rod(8, false);
  s.x = {39.5};  // its ends at 37 and 42 (= 2 across the edge)
  PictureOptions opt;
  opt.width = 600;
  opt.field = false;
  const Decoded d(render(info, s, opt, ImageFormat::Png));
  const auto [lx, ly] = pixel_of(info, s, 600, 1.0, 10);
  const auto [mx, my] = pixel_of(info, s, 600, 20, 10);
  EXPECT_NE(d.at(lx, ly), 0xffffffu);  // the part across the edge, at x = 1
  EXPECT_EQ(d.at(mx, my), 0xffffffu);  // nothing in the middle
}

// A radial colony far larger than the picture (cells a fifth of a pixel wide) is drawn as
// each pixel's cover: inside the disc (85% covered) the cells' colour, opaque; outside it the
// background; half of it coloured by each of two growth rates gives the two colours, side by
// side.
TEST(Picture, AColonyOfCellsThinnerThanAPixelIsDrawnAsTheirCover) {
  const RunInfo info = info_for("radial2d", 0);
  Snapshot s;
  const double R = 400;  // 400 um: about 200,000 rods of 3 x 1 um at spacing (3, 1.1)
  for (double x = -R; x <= R; x += 3.0)
    for (double y = -R; y <= R; y += 1.1)
      if (std::hypot(x, y) < R) {
        s.x.push_back(x); s.y.push_back(y); s.ux.push_back(1); s.uy.push_back(0); s.length.push_back(3);
        s.id.push_back(static_cast<std::int64_t>(s.id.size())); s.lineage.push_back(0);
        s.frozen.push_back(0); s.nutrient.push_back(1);
        s.growth_rate.push_back(x < 0 ? 0.0 : 8.0);
      }
  PictureOptions opt;
  opt.width = 224;  // 200 px across ~ 880 um: d = 0.23 px
  opt.field = false;
  const Decoded d(render(info, s, opt, ImageFormat::Png));
  const View v = fit_view(info, s);
  const double scale = (224 - 24.0) / v.width();
  ASSERT_LT(scale, 0.5) << "the cells must be thinner than a pixel";
  auto at = [&](double x, double y) {
    return d.at(static_cast<int>(12 + (x - v.x_lo) * scale), static_cast<int>(30 + (v.y_hi - y) * scale));
  };
  const int low[3] = {68, 1, 84}, high[3] = {253, 231, 37};  // viridis at 0 and at the top
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(channel(at(-200, 20), k), low[k], 3) << "channel " << k;
    EXPECT_NEAR(channel(at(200, -20), k), high[k], 3) << "channel " << k;
  }
  EXPECT_EQ(at(-0.95 * v.width() / 2 + v.x_lo + v.width() / 2, 0.97 * v.y_hi), 0xffffffu);  // a corner: nothing
}

TEST(Picture, EveryColourModeAndBothFormatsRender) {
  const RunInfo info = strip_info();
  const Snapshot s = one_rod(4, false);
  for (const auto& name : color_names()) {
    PictureOptions opt;
    ASSERT_TRUE(parse_color(name, opt.color));
    EXPECT_EQ(render(info, s, opt, ImageFormat::Png).substr(1, 3), "PNG") << name;
    EXPECT_NE(render(info, s, opt, ImageFormat::Svg).find("<svg"), std::string::npos) << name;
  }
  ColorBy c;
  EXPECT_FALSE(parse_color("purple", c));
}

}  // namespace
}  // namespace colony::results
