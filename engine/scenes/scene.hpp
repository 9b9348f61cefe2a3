// A scene: the initial colony, the geometry (periodic strip or open plane), how the nutrient
// window follows the front, which cells are frozen or dropped, and how the front is measured.
// Simulation drives the physics; a Scene answers the questions that depend on the geometry.
// To add a scene: subclass, implement these, and add a case to make_scene (scene.cpp).
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "engine/core/config.hpp"
#include "engine/mechanics/cells.hpp"
#include "engine/mechanics/contact_forces.hpp"
#include "engine/nutrient/nutrient_field.hpp"
#include "engine/scenes/measurements.hpp"

namespace colony {

class Scene {
 public:
  virtual ~Scene() = default;
  virtual double period_x() const = 0;  // 0: not periodic
  virtual Wall wall() const = 0;
  virtual void initial_cells(Cells& cells, std::int64_t& next_id) const = 0;
  virtual void initial_field(NutrientField& field, const Cells& cells) const = 0;
  // Moves or extends the nutrient grid so that its c0 boundary stays ahead of the front.
  virtual void follow_front(NutrientField& field, const FrontProfile& front) const = 0;
  // Freezes cells left deep behind the front (adding how many to `frozen`); marks in `drop`
  // those that can be removed. Returns how many cells may be dropped.
  virtual std::size_t freeze_behind(Cells& cells, const FrontProfile& front,
                                    std::vector<std::uint8_t>& drop, std::size_t& frozen) const = 0;
  // Over the active cells and the archived ones (archived.n = 0 but in scenes with an
  // archive_tile(): no other scene is given any).
  virtual FrontProfile measure_front(const Cells& cells, const CellView& archived) const = 0;
  // Length of the front (strip width, or circumference), um.
  virtual double front_length(const FrontProfile& front) const = 0;
  // Biomass per unit area in the bulk behind the front.
  virtual double packing_fraction(const Cells& cells, const CellView& archived, const FrontProfile& front) const = 0;
  // Scenes whose frozen interior stays frozen for good (radial2d) keep it out of the step in
  // a FrozenArchive of this tile side (um); 0: no archive.
  virtual double archive_tile() const { return 0; }
  // Friction per cell as a multiple of zeta, when not every cell feels the same (vertical2d:
  // the cells off the agar): fills `drag` and returns true; false leaves it alone (all 1).
  virtual bool free_drag(const Cells&, std::vector<double>&) const { return false; }
};

std::unique_ptr<Scene> make_scene(const RunConfig& config);

}  // namespace colony
