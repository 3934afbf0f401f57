# insitu_add_test(SOURCE [LIBS ...]): one GoogleTest program per *_test.cpp, named after its
# path (tests/kernels/raycast_test.cpp -> kernels_raycast_test), registered with CTest.
include(GoogleTest)
function(insitu_add_test source)
  file(RELATIVE_PATH rel ${CMAKE_CURRENT_SOURCE_DIR} ${source})
  string(REPLACE "/" "_" name ${rel})
  string(REPLACE ".cpp" "" name ${name})
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE insitu_pipeline GTest::gtest GTest::gmock GTest::gtest_main
    insitu_octomap_peer insitu_pcl_peer ${ARGN})
  target_compile_definitions(${name} PRIVATE
    INSITU_DATASETS_DIR="${INSITU_DATASETS_DIR}"
    INSITU_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    INSITU_BINARY="$<TARGET_FILE:insitu>")
  add_dependencies(${name} insitu)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

file(GLOB_RECURSE test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
foreach(source ${test_sources})
  insitu_add_test(${source})
endforeach()
