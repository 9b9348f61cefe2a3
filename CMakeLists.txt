cmake_minimum_required(VERSION 3.25)
project(colony VERSION 0.1.0 LANGUAGES C CXX)

# Colony growth engine (Farrell et al., PRL 2013), its run-spec layer and its tools.
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(COLONY_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(COLONY_NATIVE "Tune for this machine's CPU (-march=native); results are bit-reproducible per build" ON)
option(COLONY_BUILD_TESTS "Build the GoogleTest suite" ON)
option(COLONY_BUILD_BENCH "Build the benchmarks in bench/" ON)

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

add_compile_options(-Wall -Wextra)
# -fno-math-errno lets GCC vectorise loops that call sqrt (docs/BENCHMARKS.md). No -ffast-math:
# we keep IEEE semantics so that NaN checks and bit-for-bit determinism hold.
add_compile_options(-fno-math-errno -ffp-contract=off)
if(COLONY_NATIVE)
  add_compile_options(-march=native)
endif()
if(CMAKE_BUILD_TYPE STREQUAL "Release")
  add_compile_options(-O3)
endif()
if(COLONY_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(OpenMP REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(nlohmann_json 3 REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)

add_subdirectory(engine)
add_subdirectory(api)
add_subdirectory(results)
add_subdirectory(server)
add_subdirectory(validation)

if(COLONY_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(COLONY_BUILD_BENCH)
  add_subdirectory(bench)
endif()
