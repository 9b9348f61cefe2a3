#include "engine/scene.hpp"

#include <stdexcept>

namespace colony {

std::unique_ptr<Scene> make_strip_scene(const RunConfig& c);
std::unique_ptr<Scene> make_radial_scene(const RunConfig& c);

std::unique_ptr<Scene> make_scene(const RunConfig& c) {
  switch (c.scene) {
    case SceneKind::Strip2D: return make_strip_scene(c);
    case SceneKind::Radial2D: return make_radial_scene(c);
  }
  throw std::invalid_argument("unknown scene");
}

}  // namespace colony
