// Pictures of a snapshot, drawn with cairo: the cells as capsules coloured by a chosen quantity,
// the nutrient field as a heat map beneath them, a scale bar in um, the time and a colour key.
// 1D scenes get their profiles (c, rho, v, p) against x, and agents1d its row of cells above.
//
// Used by `colony render`, by colonyd's /jobs/{id}/frames/{n}.png and by the documentation's
// generated figures. Knows the result file, not the model: colour scales come from what the
// file states (/parameters/max_growth_rate, reference_nutrient).
#pragma once

#include <string>
#include <vector>

#include "results/snapshot.hpp"

namespace colony::results {

enum class ColorBy { Growth, Nutrient, Orientation, Frozen, Lineage };
enum class ImageFormat { Png, Svg };

// "growth", "nutrient", "orientation", "frozen", "lineage"; false for anything else.
bool parse_color(const std::string& name, ColorBy& out);
const std::vector<std::string>& color_names();

// The region of the plane a picture shows, um.
struct View {
  double x_lo = 0, x_hi = 1, y_lo = 0, y_hi = 1;
  double width() const { return x_hi - x_lo; }
  double height() const { return y_hi - y_lo; }
};

struct PictureOptions {
  ColorBy color = ColorBy::Growth;
  int width = 900;          // pixels (the height follows the view's aspect ratio)
  bool field = true;        // the nutrient heat map beneath the cells
  const View* view = nullptr;  // fixed view (movies: the same frame for every picture); null: fit
};

// The view that fits a snapshot (the strip: its width, and the front region when the colony is
// much taller than wide).
View fit_view(const RunInfo& info, const Snapshot& s);
// The smallest view holding every view in `views`.
View union_view(const std::vector<View>& views);

// The picture as PNG or SVG bytes. Throws std::runtime_error if cairo fails.
std::string render(const RunInfo& info, const Snapshot& s, const PictureOptions& opt, ImageFormat fmt);

// The pixel height a picture of `opt.width` gets for view v (what render() will produce).
int picture_height(const RunInfo& info, const View& v, int width);

}  // namespace colony::results
