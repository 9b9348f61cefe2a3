# The physics: no JSON, no HTTP. One object library per room of docs/ARCHITECTURE.md ("The
# engine, room by room"), all of them in colony_engine; the rooms depend on each other only
# through their headers (engine/ROOM/NAME.hpp).
find_package(ZLIB REQUIRED)

function(colony_engine_room name)
  add_library(colony_engine_${name} OBJECT ${ARGN})
  target_include_directories(colony_engine_${name} PUBLIC ${PROJECT_SOURCE_DIR} ${HDF5_INCLUDE_DIRS})
  target_link_libraries(colony_engine_${name} PUBLIC OpenMP::OpenMP_CXX Eigen3::Eigen)
endfunction()

# The run loop and what every model offers it: config, Model, the schedule, random numbers.
colony_engine_room(core core/model.cpp core/run.cpp)
# Rods and their contacts: geometry, the cell arrays, the Verlet list, Hertz forces, the
# stiff-stable integrators.
colony_engine_room(mechanics mechanics/cells.cpp mechanics/neighbour_list.cpp mechanics/contact_forces.cpp
                   mechanics/stiff.cpp mechanics/stiff_step.cpp)
# The diffusing nutrient: the 2D grid and the 1D line.
colony_engine_room(nutrient nutrient/nutrient_field.cpp nutrient/field1d.cpp)
# The 2D agent model's step: growth and division, and Simulation::step.
colony_engine_room(agents2d agents2d/simulation.cpp agents2d/growth.cpp agents2d/frozen_archive.cpp)
# The 2D scenes (strip, radial, vertical): initial colony, nutrient window, freezing, the front.
colony_engine_room(scenes scenes/scene.cpp scenes/strip_scene.cpp scenes/radial_scene.cpp scenes/vertical_scene.cpp
                   scenes/front_outline.cpp scenes/measurements.cpp)
# The 1D models: rods on a line and the two continuum PDEs.
colony_engine_room(oned oned/agents1d.cpp oned/continuum1d.cpp)
# What leaves the engine: the result file, the journal and checkpoints, the state archive.
colony_engine_room(output output/h5_writer.cpp output/state_archive.cpp)
target_compile_definitions(colony_engine_output PRIVATE COLONY_VERSION="${PROJECT_VERSION}")

add_library(colony_engine STATIC
  $<TARGET_OBJECTS:colony_engine_core> $<TARGET_OBJECTS:colony_engine_mechanics>
  $<TARGET_OBJECTS:colony_engine_nutrient> $<TARGET_OBJECTS:colony_engine_agents2d>
  $<TARGET_OBJECTS:colony_engine_scenes> $<TARGET_OBJECTS:colony_engine_oned>
  $<TARGET_OBJECTS:colony_engine_output>)
target_include_directories(colony_engine PUBLIC ${PROJECT_SOURCE_DIR} ${HDF5_INCLUDE_DIRS})
target_link_libraries(colony_engine PUBLIC OpenMP::OpenMP_CXX ${HDF5_C_LIBRARIES} Eigen3::Eigen ZLIB::ZLIB)
