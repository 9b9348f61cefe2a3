# The reproduction of the paper (docs/VALIDATION.md): scripts/validate runs it in full, CI runs
# the reduced version (label validation).
# Charts (SVG) and pictures (PNG, drawn with cairo): also used by bench/.
add_library(colony_chart STATIC chart.cpp)
target_include_directories(colony_chart PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(colony_chart PUBLIC colony_results)
# Reference travelling waves by ODE shooting (standard library only): what the PDE runs are
# held against; also tested on its own (tests/validation).
add_library(colony_travelling_wave STATIC travelling_wave.cpp)
target_include_directories(colony_travelling_wave PUBLIC ${PROJECT_SOURCE_DIR})
add_executable(colony-validate validate.cpp)
target_link_libraries(colony-validate PRIVATE colony_api colony_chart colony_results colony_travelling_wave)
