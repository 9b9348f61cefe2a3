include(GoogleTest)

add_library(colony_test_support STATIC support/h5_compare.cpp support/specs.cpp)
target_include_directories(colony_test_support PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(colony_test_support PUBLIC colony_api GTest::gtest)

add_executable(colony_engine_tests
  engine/test_geometry.cpp
  engine/test_contacts.cpp
  engine/test_neighbour_list.cpp
  engine/test_growth.cpp
  engine/test_nutrient.cpp
  engine/test_one_d.cpp
  engine/test_vertical.cpp
  engine/test_scenes.cpp
  engine/test_freezing.cpp
  engine/test_stiff.cpp
  engine/test_h5_writer.cpp
  engine/test_checkpoint.cpp
  engine/test_frozen_archive.cpp)
target_link_libraries(colony_engine_tests PRIVATE colony_test_support GTest::gtest_main)
# Tests run two at a time, each with two OpenMP threads: passive waiting keeps the
# oversubscribed threads from spinning against each other.
set(COLONY_TEST_ENV "OMP_WAIT_POLICY=PASSIVE")
gtest_discover_tests(colony_engine_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS engine ENVIRONMENT "${COLONY_TEST_ENV}")

# The front measure against hand-placed rods: part of the reduced validation too (label).
add_executable(colony_front_tests engine/test_front_outline.cpp)
target_link_libraries(colony_front_tests PRIVATE colony_test_support GTest::gtest_main)
gtest_discover_tests(colony_front_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS validation ENVIRONMENT "${COLONY_TEST_ENV}")

add_executable(colony_api_tests api/test_run_spec.cpp api/test_spec_bounds.cpp api/test_sweep.cpp)
target_link_libraries(colony_api_tests PRIVATE colony_test_support GTest::gtest_main)
target_compile_definitions(colony_api_tests PRIVATE COLONY_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(colony_api_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS api ENVIRONMENT "${COLONY_TEST_ENV}")

# Checkpoint and resume through the runner: every scene and integrator, damaged checkpoints.
add_executable(colony_resume_tests api/test_resume.cpp)
target_link_libraries(colony_resume_tests PRIVATE colony_test_support GTest::gtest_main)
gtest_discover_tests(colony_resume_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS checkpoint ENVIRONMENT "${COLONY_TEST_ENV}")

# kill -9 of colony run at 20 moments (random, and mid checkpoint / journal / snapshot write).
add_test(NAME checkpoint.kill_resume
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/checkpoint/kill_resume.py $<TARGET_FILE:colony>
                 ${CMAKE_CURRENT_BINARY_DIR}/kill_resume)
set_tests_properties(checkpoint.kill_resume PROPERTIES LABELS checkpoint ENVIRONMENT "${COLONY_TEST_ENV}")

# kill -9 of colonyd while its jobs run; continuations through the service.
add_test(NAME checkpoint.daemon_kill
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/checkpoint/daemon_kill.py $<TARGET_FILE:colonyd>
                 $<TARGET_FILE:colony> ${CMAKE_CURRENT_BINARY_DIR}/daemon_kill)
set_tests_properties(checkpoint.daemon_kill PROPERTIES LABELS checkpoint ENVIRONMENT "${COLONY_TEST_ENV}")

# A sweep on a real one-node Slurm cluster (slurmctld, slurmd, munged started by the test in a
# temporary folder; Debian's slurm-wlm and munge, which scripts/test installs): scancel, a
# colonyd restart and a node failure mid-sweep; files equal to the local executor's and to
# colony run's. Needs root (the daemons run as root); skipped otherwise.
add_test(NAME slurm.sweep
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/slurm/sweep_on_slurm.py $<TARGET_FILE:colonyd>
                 $<TARGET_FILE:colony> ${CMAKE_CURRENT_BINARY_DIR}/slurm_sweep)
set_tests_properties(slurm.sweep PROPERTIES LABELS slurm TIMEOUT 900 SKIP_RETURN_CODE 77 ENVIRONMENT "${COLONY_TEST_ENV}")

# The reference travelling waves of the validation report (no engine: ODE shooting only).
add_executable(colony_validation_tests validation/test_travelling_wave.cpp)
target_link_libraries(colony_validation_tests PRIVATE colony_travelling_wave GTest::gtest_main)
gtest_discover_tests(colony_validation_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS validation)

# The JSON Schema and the checker agree on random and boundary specs of every scene (Debian's
# python3-jsonschema as the independent validator).
add_test(NAME api.schema_agreement
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/api/schema_agreement.py $<TARGET_FILE:colony>)
set_tests_properties(api.schema_agreement PROPERTIES LABELS api TIMEOUT 300)

# OGC API - Processes clients: OWSLib, swagger-parser on /api, the job lifecycle and job list.
add_test(NAME server.ogc_clients
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/server/ogc_clients.py $<TARGET_FILE:colonyd>
                 ${CMAKE_CURRENT_SOURCE_DIR}/openapi)
set_tests_properties(server.ogc_clients PROPERTIES LABELS server TIMEOUT 300)

# Pictures of hand-made snapshots (cairo).
add_executable(colony_results_tests results/test_picture.cpp)
target_link_libraries(colony_results_tests PRIVATE colony_results GTest::gtest_main)
gtest_discover_tests(colony_results_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS results)

# Files that open where people work: a checker of the H5MD 1.1 rules on a file of every scene, and
# ParaView's XDMF reader (pvbatch) on the sidecar, compared with h5py number for number.
add_test(NAME results.h5md_rules
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/results/check_h5md.py $<TARGET_FILE:colony>
                 ${PROJECT_SOURCE_DIR}/examples ${CMAKE_BINARY_DIR}/test-h5md)
set_tests_properties(results.h5md_rules PROPERTIES LABELS results TIMEOUT 300 ENVIRONMENT "${COLONY_TEST_ENV}")
add_test(NAME results.xdmf_in_paraview
         COMMAND /usr/bin/pvbatch ${CMAKE_CURRENT_SOURCE_DIR}/results/xdmf_in_paraview.py $<TARGET_FILE:colony>
                 ${PROJECT_SOURCE_DIR}/examples ${CMAKE_BINARY_DIR}/test-xdmf)
set_tests_properties(results.xdmf_in_paraview PROPERTIES LABELS results TIMEOUT 300 ENVIRONMENT "${COLONY_TEST_ENV}")

# The Python client (python/colony) and its P3 example against a real colonyd.
add_test(NAME python.client COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/python/test_client.py
                                    $<TARGET_FILE:colonyd> ${CMAKE_BINARY_DIR}/test-python-client)
set_tests_properties(python.client PROPERTIES LABELS python TIMEOUT 300 ENVIRONMENT "${COLONY_TEST_ENV};MPLBACKEND=Agg")

add_test(NAME cli.exit_codes
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_cli.sh $<TARGET_FILE:colony> ${PROJECT_SOURCE_DIR}/examples)
set_tests_properties(cli.exit_codes PROPERTIES LABELS cli TIMEOUT 300 ENVIRONMENT "${COLONY_TEST_ENV}")

# The daemon, end to end over HTTP on 127.0.0.1 (each test starts its own colonyd).
add_executable(colony_server_tests server/daemon.cpp server/test_colonyd.cpp server/test_job_store.cpp server/test_hostile.cpp server/test_sweeps.cpp
               server/test_jobs_page.cpp)
target_link_libraries(colony_server_tests PRIVATE colony_test_support colony_server GTest::gtest_main)
add_dependencies(colony_server_tests colonyd colony)
target_compile_definitions(colony_server_tests PRIVATE COLONYD_PATH="$<TARGET_FILE:colonyd>"
                           COLONY_CLI_PATH="$<TARGET_FILE:colony>")
gtest_discover_tests(colony_server_tests DISCOVERY_TIMEOUT 60
                     PROPERTIES LABELS server TIMEOUT 600 ENVIRONMENT "${COLONY_TEST_ENV}")

add_test(NAME scripts.serve COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/test_serve.sh ${PROJECT_SOURCE_DIR})
if(COLONY_SANITIZE)
  set(COLONY_SETUP_ARGS "--sanitize")
endif()
set_tests_properties(scripts.serve PROPERTIES LABELS scripts TIMEOUT 600 RUN_SERIAL TRUE
                     ENVIRONMENT "COLONY_BUILD_DIR=${CMAKE_BINARY_DIR};COLONY_SETUP_ARGS=${COLONY_SETUP_ARGS}")

# The reproduction at reduced size (docs/VALIDATION.md is the full one, scripts/validate): the
# same studies and analysis, small runs, checks of each trend.
add_test(NAME validation.quick
         COMMAND colony-validate --quick --fresh --jobs 2 --out ${CMAKE_BINARY_DIR}/validation-quick
                 --work ${CMAKE_BINARY_DIR}/validation-quick/runs)
# Under the sanitizers the same runs take ~5x longer (386 s of single-thread run time at -O3).
if(COLONY_SANITIZE)
  set(COLONY_VALIDATION_TIMEOUT 5400)
else()
  set(COLONY_VALIDATION_TIMEOUT 900)
endif()
set_tests_properties(validation.quick PROPERTIES LABELS validation TIMEOUT ${COLONY_VALIDATION_TIMEOUT} ENVIRONMENT "${COLONY_TEST_ENV}")
