# The run spec: parse, defaults, ranges, JSON Schema; the bridge from a spec to an engine run.
add_library(colony_api run_spec.cpp runner.cpp job.cpp json_input.cpp sweep.cpp)
target_include_directories(colony_api PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(colony_api PUBLIC colony_engine colony_results nlohmann_json::nlohmann_json)
