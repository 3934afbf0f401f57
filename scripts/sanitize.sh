#!/usr/bin/env bash
# Builds a test subset with sanitizers (gcc, its own build dir, ccache) and runs it with ctest.
#   scripts/sanitize.sh address   # ASan + UBSan + LSan, build-asan/: the kernel, schema and fuzz-corpus tests
#   scripts/sanitize.sh thread    # TSan, build-tsan/: the kernel, scheduler and DAG tests
# The subsets are the tests that link no more than insitu_kernels (tests/CMakeLists.txt), so a
# sanitizer build compiles neither the stages nor the pipeline; the README's "Fuzzing and
# sanitizers" says why.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$here"

kind=${1:?usage: scripts/sanitize.sh address|thread}
case "$kind" in
  address)
    build_dir=${BUILD_DIR:-build-asan}
    sanitizer=address,undefined
    filter='^(kernels|schemas|fuzz)_'
    export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}
    export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
    export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$here/scripts/lsan.supp}
    ;;
  thread)
    build_dir=${BUILD_DIR:-build-tsan}
    sanitizer=thread
    # The kernel tests too: their parallel loops (kernels/parallel.h) run on std::thread workers
    # under TSan instead of std::execution::par, whose oneTBB backend is not instrumented (TSan
    # would not see its joins and would report every loop; 33 false reports when tried).
    filter='^(kernels_.*|pipeline_scheduler_test|pipeline_dag_test)$'
    export TSAN_OPTIONS=${TSAN_OPTIONS:-halt_on_error=1:second_deadlock_stack=1:suppressions=$here/scripts/tsan.supp}
    ;;
  *) echo "scripts/sanitize.sh: unknown kind '$kind' (address or thread)" >&2; exit 2 ;;
esac

launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
# -O1 -g1 (line tables, for the reports' stacks): a sanitized test file compiles in about half the
# CPU time of RelWithDebInfo's -O2 -g (kernels/icp_test.cpp: 26 s against 48 s), which keeps CI short.
cmake -S . -B "$build_dir" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DINSITU_SANITIZER="$sanitizer" \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" \
  -DINSITU_TEST_FILTER="$filter" -DINSITU_BUILD_BENCHMARKS=OFF "${launcher[@]}" >/dev/null
# Only the filtered tests (insitu_tests, tests/CMakeLists.txt; the default target would also
# build the stages, the pipeline and bin/insitu).
cmake --build "$build_dir" -j"$(nproc)" --target insitu_tests
# Left to the Release tier: tests whose time is a brute-force reference at scale on one thread
# (a numeric IK solver, a voxel-by-voxel shell of every capsule, the home region freed on a
# 1 cm grid), 20-30 s each under a sanitizer. The same functions run under both sanitizers in
# the smaller tests of the same programs.
at_scale='^(UrKinematics\.FindsEverySolutionANumericSolverFinds'
at_scale+='|ArmMapCheck\.SurfaceProbesAtTwoCentimetres'
at_scale+='|HomeRegion\.ItsConfigurationsAreFreeAtAFinerMapAsAtTheDenseCell)$'
ctest --test-dir "$build_dir" --output-on-failure -j"$(nproc)" -E "$at_scale"
