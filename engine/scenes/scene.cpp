#include "engine/scenes/scene.hpp"

#include <stdexcept>
#include <string>

namespace colony {

std::unique_ptr<Scene> make_strip_scene(const RunConfig& c);
std::unique_ptr<Scene> make_radial_scene(const RunConfig& c);
std::unique_ptr<Scene> make_vertical_scene(const RunConfig& c);

std::unique_ptr<Scene> make_scene(const RunConfig& c) {
  switch (c.scene) {
    case SceneKind::Strip2D: return make_strip_scene(c);
    case SceneKind::Radial2D: return make_radial_scene(c);
    case SceneKind::Vertical2D: return make_vertical_scene(c);
    default: break;
  }
  throw std::invalid_argument(std::string("not a 2D agent scene: ") + scene_name(c.scene));
}

}  // namespace colony
