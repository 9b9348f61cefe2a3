find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
pkg_check_modules(SQLITE3 REQUIRED IMPORTED_TARGET sqlite3)
find_package(Threads REQUIRED)

add_executable(colony colony_cli.cpp)
target_link_libraries(colony PRIVATE colony_api colony_results colony_chart)

# The daemon's parts, as a library so that tests can use them directly.
add_library(colony_server STATIC job_store.cpp event_hub.cpp worker_pool.cpp slurm_executor.cpp subprocess.cpp http_api.cpp event_stream.cpp openapi.cpp
            file_serving.cpp http_front.cpp)
target_include_directories(colony_server PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(colony_server PUBLIC colony_api colony_results PkgConfig::HTTPLIB PkgConfig::SQLITE3 Threads::Threads)

add_executable(colonyd colonyd.cpp)
target_link_libraries(colonyd PRIVATE colony_server)
target_compile_definitions(colonyd PRIVATE COLONY_WEB_DIR="${PROJECT_SOURCE_DIR}/web")
