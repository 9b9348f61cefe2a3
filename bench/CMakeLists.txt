add_executable(bench_growth bench_growth.cpp)
target_link_libraries(bench_growth PRIVATE colony_api)

add_executable(bench_service bench_service.cpp)
target_link_libraries(bench_service PRIVATE colony_server)

add_executable(bench_numerics bench_numerics.cpp)
target_link_libraries(bench_numerics PRIVATE colony_api colony_chart)

add_executable(bench_contacts bench_contacts.cpp)
target_link_libraries(bench_contacts PRIVATE colony_api)

# The neighbour-list rebuild on a run's last snapshot (reads it with validation/'s HDF5 reader).
add_executable(bench_snapshot bench_snapshot.cpp)
target_link_libraries(bench_snapshot PRIVATE colony_api colony_results)

# A snapshot of 1e7 cells written, read back and drawn (no growth run).
add_executable(bench_large_snapshot bench_large_snapshot.cpp)
target_link_libraries(bench_large_snapshot PRIVATE colony_api colony_results)

# One state continued under several numerics (a large run's reference, without regrowing it).
add_executable(bench_from_state bench_from_state.cpp)
target_link_libraries(bench_from_state PRIVATE colony_api)
