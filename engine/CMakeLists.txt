# The physics: no JSON, no HTTP.
add_library(colony_engine
  agents1d.cpp
  cells.cpp
  continuum1d.cpp
  contact_forces.cpp
  field1d.cpp
  front_outline.cpp
  growth.cpp
  h5_writer.cpp
  measurements.cpp
  model.cpp
  neighbour_list.cpp
  nutrient_field.cpp
  radial_scene.cpp
  run.cpp
  scene.cpp
  simulation.cpp
  state_archive.cpp
  stiff.cpp
  stiff_step.cpp
  strip_scene.cpp
  vertical_scene.cpp)
target_include_directories(colony_engine PUBLIC ${PROJECT_SOURCE_DIR} ${HDF5_INCLUDE_DIRS})
target_compile_definitions(colony_engine PRIVATE COLONY_VERSION="${PROJECT_VERSION}")
find_package(ZLIB REQUIRED)
target_link_libraries(colony_engine PUBLIC OpenMP::OpenMP_CXX ${HDF5_C_LIBRARIES} Eigen3::Eigen ZLIB::ZLIB)
