# Reading result files back, and what people look at: pictures and movies of snapshots (cairo)
# and the XDMF sidecar that lets ParaView open a result. Used by the CLI, the daemon, the
# validation report and the tests; it knows the file's layout, not the model.
find_package(PkgConfig REQUIRED)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo cairo-svg)
find_package(ZLIB REQUIRED)
add_library(colony_results STATIC h5file.cpp snapshot.cpp picture.cpp movie.cpp xdmf.cpp)
target_include_directories(colony_results PUBLIC ${PROJECT_SOURCE_DIR} ${HDF5_INCLUDE_DIRS})
target_link_libraries(colony_results PUBLIC ${HDF5_C_LIBRARIES} nlohmann_json::nlohmann_json PkgConfig::CAIRO ZLIB::ZLIB)
