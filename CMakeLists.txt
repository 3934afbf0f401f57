cmake_minimum_required(VERSION 3.22)
project(insitu VERSION 0.1.0 LANGUAGES CXX C)

# Layering, enforced by the targets (a link that is not declared does not compile: a target's
# include path holds the headers of what it links and nothing else, cmake/InsituTargets.cmake):
#   insitu_schemas <- insitu_kernels <- insitu_stages <- insitu_sim <- insitu_pipeline <- bin/insitu
# insitu_sim (pipeline/sim) holds the true world: scene geometry, the ray-cast scanner, the
# arm's clearance to the real obstacles. Only insitu_pipeline links it; the planners in
# insitu_stages never can, so they cannot see the ground truth. tests/layering checks that an
# upward include fails to compile.

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  # Tests run OctoMap, PCL and the kernels at full size: a debug build is ~12x slower.
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(BUILD_TESTING "Build the tests" ON)
option(INSITU_BUILD_BENCHMARKS "Build the Google Benchmark programs in bench/" ON)
set(INSITU_SANITIZER "" CACHE STRING "Sanitizers to build with: address, undefined, thread, or address,undefined")
option(INSITU_WARNINGS_AS_ERRORS "Treat warnings as errors" OFF)
# The fuzz build (clang only, its own build dir): insitu_schemas and the libFuzzer targets of
# fuzz/, instrumented with libFuzzer's coverage, AddressSanitizer and UBSan; nothing else.
option(INSITU_FUZZ "Build only the libFuzzer targets in fuzz/ (clang)" OFF)
# A regular expression on test program names (kernels_icp_test, ...): only matching tests are
# built and registered. Sanitizer builds use it to build a subset; empty means every test.
set(INSITU_TEST_FILTER "" CACHE STRING "Build only the test programs whose names match this regex")

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)            # only as libstdc++'s std::execution backend
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(PNG REQUIRED)
find_package(embree 3 REQUIRED)
find_package(fcl REQUIRED)
find_package(Threads REQUIRED)
find_package(octomap REQUIRED)
find_package(Ceres REQUIRED)
find_package(ompl REQUIRED)           # SBIC-PRM (stages/): state space, sampler, nearest neighbours
find_package(CGAL REQUIRED)           # header-only; stages/mesh_reconstruction.cpp alone includes it
# PCL is a peer for tests and benchmarks only (normals, ICP); insitu itself does not use it.
if(BUILD_TESTING OR INSITU_BUILD_BENCHMARKS)
  find_package(PCL REQUIRED COMPONENTS common kdtree search features registration)
  add_library(insitu_pcl_peer INTERFACE)
  target_include_directories(insitu_pcl_peer SYSTEM INTERFACE ${PCL_INCLUDE_DIRS})
  target_link_libraries(insitu_pcl_peer INTERFACE ${PCL_LIBRARIES})
  target_compile_definitions(insitu_pcl_peer INTERFACE ${PCL_DEFINITIONS})
  add_library(insitu_octomap_peer INTERFACE)
  target_include_directories(insitu_octomap_peer SYSTEM INTERFACE ${OCTOMAP_INCLUDE_DIRS})
  target_link_libraries(insitu_octomap_peer INTERFACE ${OCTOMAP_LIBRARIES})
endif()

add_library(insitu_options INTERFACE)
target_compile_options(insitu_options INTERFACE
  -Wall -Wextra -Wpedantic -Wno-unused-parameter
  $<$<BOOL:${INSITU_WARNINGS_AS_ERRORS}>:-Werror>)
if(INSITU_SANITIZER)
  # -fno-sanitize-recover: a UBSan finding fails the test instead of printing and going on.
  target_compile_options(insitu_options INTERFACE -fsanitize=${INSITU_SANITIZER} -fno-omit-frame-pointer
    -fno-sanitize-recover=all)
  target_link_options(insitu_options INTERFACE -fsanitize=${INSITU_SANITIZER})
endif()
if(INSITU_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "INSITU_FUZZ needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_C_COMPILER=clang")
  endif()
  target_compile_options(insitu_options INTERFACE -fsanitize=fuzzer-no-link,address,undefined
    -fno-sanitize-recover=all -fno-omit-frame-pointer -g)
  target_link_options(insitu_options INTERFACE -fsanitize=address,undefined)
endif()
# libstdc++ runs std::execution::par on oneTBB when <tbb/tbb.h> exists; without TBB linked it
# fails to link, without the header it silently runs serially. Our code never includes TBB.
target_link_libraries(insitu_options INTERFACE TBB::tbb Threads::Threads)

include(cmake/InsituTargets.cmake)
set(INSITU_DATASETS_DIR ${CMAKE_CURRENT_SOURCE_DIR}/datasets)

add_subdirectory(schemas)
# fuzz/ defines insitu_fuzz_protocol, which tests/fuzz links too, and with INSITU_FUZZ the targets.
add_subdirectory(fuzz)
if(INSITU_FUZZ)
  return()
endif()
add_subdirectory(kernels)
add_subdirectory(stages)
add_subdirectory(pipeline)

if(BUILD_TESTING OR INSITU_BUILD_BENCHMARKS)
  # tests/support/*.h: header-only helpers of the tests and benchmarks ("tests/support/foo.h").
  insitu_header_dir(test_support_dir test_support tests/support)
  add_library(insitu_test_support INTERFACE)
  target_include_directories(insitu_test_support INTERFACE ${test_support_dir})
endif()
if(BUILD_TESTING)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(INSITU_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
