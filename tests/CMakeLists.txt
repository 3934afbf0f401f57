# insitu_add_test(SOURCE [LIBS ...]): one GoogleTest program per *_test.cpp, named after its
# path (tests/kernels/raycast_test.cpp -> kernels_raycast_test), registered with CTest.
#
# A test links the least it uses, so the sanitizer builds (scripts/sanitize.sh) of the kernel,
# schema, scheduler and DAG tests compile neither the stages nor the pipeline: tests/kernels
# link insitu_kernels (and FCL, arm_map_check_test's peer), tests/schemas insitu_schemas,
# tests/fuzz insitu_fuzz_protocol (insitu_schemas and pipeline/executor_protocol.cpp, what the
# fuzz targets link), the scheduler and DAG tests insitu_kernels and the two pipeline files they
# test. Every other test links insitu_pipeline and the PCL and OctoMap peers, and is built after
# bin/insitu. A test sees the headers of what it links and no others (cmake/InsituTargets.cmake),
# and tests/support's through insitu_test_support.
#
# insitu_tests builds every registered test program: one target, so that `cmake --build -j2
# --target insitu_tests` compiles them in parallel (a list of --target names is built one
# target after the other by the Makefile generator, and a test program is one file).
include(GoogleTest)
add_custom_target(insitu_tests)
insitu_header_dir(scheduler_header_dir scheduler_tests
  pipeline/dag.h pipeline/scheduler.h stages/stage.h)
function(insitu_add_test source)
  file(RELATIVE_PATH rel ${CMAKE_CURRENT_SOURCE_DIR} ${source})
  string(REPLACE "/" "_" name ${rel})
  string(REPLACE ".cpp" "" name ${name})
  add_executable(${name} ${source})
  if(rel MATCHES "^kernels/")
    target_link_libraries(${name} PRIVATE insitu_kernels fcl)
  elseif(rel MATCHES "^schemas/")
    target_link_libraries(${name} PRIVATE insitu_schemas)
  elseif(rel MATCHES "^fuzz/")
    target_link_libraries(${name} PRIVATE insitu_fuzz_protocol)
  elseif(name MATCHES "^pipeline_(scheduler|dag)_test$")
    # The headers of the two files compiled in and of the header-only stages/stage.h they include;
    # nothing else of pipeline/ or stages/.
    target_sources(${name} PRIVATE ${PROJECT_SOURCE_DIR}/pipeline/dag.cpp ${PROJECT_SOURCE_DIR}/pipeline/scheduler.cpp)
    target_include_directories(${name} PRIVATE ${scheduler_header_dir})
    target_link_libraries(${name} PRIVATE insitu_kernels)
  else()
    target_link_libraries(${name} PRIVATE insitu_pipeline insitu_octomap_peer insitu_pcl_peer)
    add_dependencies(${name} insitu)
  endif()
  target_link_libraries(${name} PRIVATE insitu_test_support
    GTest::gtest GTest::gmock GTest::gtest_main ${ARGN})
  target_compile_definitions(${name} PRIVATE
    INSITU_DATASETS_DIR="${INSITU_DATASETS_DIR}"
    INSITU_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    INSITU_BINARY="$<TARGET_FILE:insitu>")
  add_dependencies(insitu_tests ${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

add_subdirectory(layering)  # the layering checks (cmake/InsituTargets.cmake)

file(GLOB_RECURSE test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
foreach(source ${test_sources})
  get_filename_component(dir ${source} DIRECTORY)
  file(RELATIVE_PATH rel ${CMAKE_CURRENT_SOURCE_DIR} ${dir})
  get_filename_component(stem ${source} NAME_WE)
  string(REPLACE "/" "_" name "${rel}_${stem}")
  if(INSITU_TEST_FILTER STREQUAL "" OR name MATCHES "${INSITU_TEST_FILTER}")
    insitu_add_test(${source})
  endif()
endforeach()

# The outputs of the bundled scenes at seed 1 (model.ply, mesh.ply, workspace.bt and the scans
# of report.json, times aside) are checked against the digests committed in tests/pipeline/
# output_digests.json by the ScanLoop tests that run those scenes (scan_loop_test.cpp, through
# scripts/output_digests.py --check-run), so that no scene runs twice.

# The redesign's size bounds (issue 18): no source file of kernels/, stages/ or pipeline/ over
# 700 lines, run_scan at most 100 (scripts/check_sizes.py).
if(INSITU_TEST_FILTER STREQUAL "" AND NOT INSITU_SANITIZER)
  find_package(Python3 REQUIRED COMPONENTS Interpreter)
  add_test(NAME source_sizes COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/check_sizes.py)
  # The scene suite is what scripts/make_suite.py generates (from the committed meshes where
  # assimp-testmodels is not installed); SuiteScene.* checks that its scenes load.
  add_test(NAME make_suite_check
           COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/make_suite.py --check)
  # The settings matrix's scenes (issue 22) change what they say and pass the scene checks.
  add_test(NAME make_settings_matrix_check
           COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/make_settings_matrix.py
                   --check)
endif()
