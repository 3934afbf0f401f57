# libFuzzer targets for every parser of hostile input (configured only with -DINSITU_FUZZ=ON and
# clang; see the top-level CMakeLists). Each links insitu_schemas and pipeline/executor_protocol.cpp
# (compiled once, into insitu_fuzz_protocol), so the fuzz build compiles nothing else of insitu.
# Run: build-fuzz/bin/scene_fuzz -max_total_time=600 fuzz/corpus/scene  (scripts/fuzz.sh)
#
# insitu_fuzz_protocol is defined in every build: tests/fuzz (the corpus replay) links it too.
# Its headers are fuzz/ and, of pipeline/, the one protocol header it compiles; EXCLUDE_FROM_ALL,
# it is built only for a target that links it.
add_library(insitu_fuzz_protocol STATIC EXCLUDE_FROM_ALL
  ${PROJECT_SOURCE_DIR}/pipeline/executor_protocol.cpp)
insitu_header_dir(fuzz_header_dir fuzz fuzz pipeline/executor_protocol.h)
target_include_directories(insitu_fuzz_protocol PUBLIC ${fuzz_header_dir})
target_link_libraries(insitu_fuzz_protocol PUBLIC insitu_schemas)
if(NOT INSITU_FUZZ)
  return()
endif()

add_custom_target(insitu_fuzz)  # all five, built in parallel (scripts/fuzz.sh)
foreach(target scene dataset png executor_response mesh)
  add_executable(${target}_fuzz ${target}_fuzz.cpp)
  target_link_libraries(${target}_fuzz PRIVATE insitu_fuzz_protocol)
  target_compile_definitions(${target}_fuzz PRIVATE INSITU_DATASETS_DIR="${INSITU_DATASETS_DIR}")
  target_link_options(${target}_fuzz PRIVATE -fsanitize=fuzzer)
  add_dependencies(insitu_fuzz ${target}_fuzz)
endforeach()
