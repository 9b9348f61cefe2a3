add_executable(colony colony_cli.cpp)
target_link_libraries(colony PRIVATE colony_api)
