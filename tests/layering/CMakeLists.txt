# The layering of cmake/InsituTargets.cmake, proved by compiling. Each case is a target that
# compiles probe.cpp, which includes one header, and links one layer's library; a test builds it
# (`cmake --build` on this build tree, build_probe.cmake). An upward include must fail for the
# right reason, the compiler finding no such header; the same probe including a header its layer
# may use must build, so a failing case is known to fail for its include alone.
#
# The probes are EXCLUDE_FROM_ALL (only these tests build them) and the tests take one lock, so two
# builds never run at once in the same tree. In a tree that is already built (the Release build,
# then ctest), each builds only the one probe.
function(insitu_layering_case name library header expect)
  set(target layering_${name})
  if(NOT (INSITU_TEST_FILTER STREQUAL "" OR target MATCHES "${INSITU_TEST_FILTER}"))
    return()
  endif()
  add_library(${target} OBJECT EXCLUDE_FROM_ALL probe.cpp)
  target_link_libraries(${target} PRIVATE ${library})
  target_compile_definitions(${target} PRIVATE INSITU_LAYERING_HEADER="${header}")
  add_test(NAME ${target}
    COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
            -DTARGET=${target} -DHEADER=${header} -DEXPECT=${expect}
            -P ${CMAKE_CURRENT_SOURCE_DIR}/build_probe.cmake)
  set_tests_properties(${target} PROPERTIES RESOURCE_LOCK insitu_build_tree TIMEOUT 900)
endfunction()

# schemas <- kernels
insitu_layering_case(schemas_builds_schemas   insitu_schemas schemas/scene.h         builds)
insitu_layering_case(schemas_sees_no_kernels  insitu_schemas kernels/parallel.h      not_found)
# kernels <- stages
insitu_layering_case(kernels_builds_kernels   insitu_kernels kernels/voxel_raycast.h builds)
insitu_layering_case(kernels_sees_no_stages   insitu_kernels stages/stage.h          not_found)
# stages <- pipeline/sim and pipeline: the planners never see the true world
insitu_layering_case(stages_builds_stages     insitu_stages  stages/executor_stages.h builds)
insitu_layering_case(stages_sees_no_pipeline  insitu_stages  pipeline/dag.h          not_found)
insitu_layering_case(stages_sees_no_sim       insitu_stages  pipeline/sim/world.h    not_found)
# pipeline/sim <- pipeline: the nested folder hands out none of its parent's headers
insitu_layering_case(sim_builds_sim           insitu_sim     pipeline/sim/sim_executor.h builds)
insitu_layering_case(sim_sees_no_pipeline     insitu_sim     pipeline/dag.h          not_found)
