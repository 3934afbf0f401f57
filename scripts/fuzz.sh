#!/usr/bin/env bash
# Builds the libFuzzer targets (clang, ASan + UBSan, in build-fuzz/) and runs each for SECONDS
# (default 20) from its seed corpus fuzz/corpus/TARGET and past findings fuzz/regressions/TARGET,
# as many side by side as there are cores (each fuzzer is one process on one core, so every
# target gets its SECONDS of a core, and the tier takes the time of ceil(targets / cores) runs).
# New interesting inputs go to build-fuzz/corpus/TARGET (kept between runs, not committed);
# a finding is written to build-fuzz/findings/ and the script fails.
#   scripts/fuzz.sh                  # every target, 20 s each (what CI runs)
#   scripts/fuzz.sh 600 png          # one target, 10 minutes
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$here"

seconds=${1:-20}
shift || true
targets=("$@")
# mesh runs assimp, Debian's uninstrumented build: ASan cannot see assimp's own writes, so a
# heap overflow inside it shows only later, as a corrupted allocator chunk or a crash in another
# input. The overflows found so far are refused before assimp runs (schemas/mesh_io.cpp).
((${#targets[@]})) || targets=(scene dataset png executor_response mesh)

build_dir=${FUZZ_BUILD_DIR:-build-fuzz}
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
cmake -S . -B "$build_dir" -DINSITU_FUZZ=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_C_COMPILER=clang \
  -DBUILD_TESTING=OFF -DINSITU_BUILD_BENCHMARKS=OFF "${launcher[@]}" >/dev/null
cmake --build "$build_dir" -j"$(nproc)" --target insitu_fuzz

mkdir -p "$build_dir/findings"
export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$here/scripts/lsan.supp}

# One target, its log in findings/TARGET.log and its exit status in findings/TARGET.status.
# Always returns 0, so that `wait -n` under `set -e` does not end the script.
fuzz_one() {
  local t=$1 work="$build_dir/corpus/$1" seeds=("fuzz/corpus/$1") dict=()
  mkdir -p "$work"
  [ -d "fuzz/regressions/$t" ] && seeds+=("fuzz/regressions/$t")
  [ "$t" != png ] && dict=(-dict=fuzz/json.dict)
  [ "$t" = mesh ] && dict=(-dict=fuzz/mesh.dict)
  local status=0
  nice "$build_dir/bin/${t}_fuzz" -max_total_time="$seconds" -rss_limit_mb=2048 -timeout=10 \
    -print_final_stats=1 -artifact_prefix="$build_dir/findings/$t-" "${dict[@]}" \
    "$work" "${seeds[@]}" >"$build_dir/findings/$t.log" 2>&1 || status=$?
  echo "$status" >"$build_dir/findings/$t.status"
}

jobs_max=$(nproc)
for t in "${targets[@]}"; do
  while (($(jobs -rp | wc -l) >= jobs_max)); do wait -n; done
  echo "insitu fuzz: $t for ${seconds} s"
  rm -f "$build_dir/findings/$t.status"
  fuzz_one "$t" &
done
wait

# The results in the targets' order, whatever order they finished in.
status=0
for t in "${targets[@]}"; do
  log="$build_dir/findings/$t.log"
  if [ "$(cat "$build_dir/findings/$t.status" 2>/dev/null)" = 0 ]; then
    echo "insitu fuzz: $t"
    grep -E '^(#[0-9]+\s+DONE|Done [0-9]+ runs|stat::number_of_executed_units)' "$log" | tail -2 || true
  else
    status=1
    echo "insitu fuzz: $t found a problem (log $log, input in $build_dir/findings/):"
    tail -n 60 "$log"
  fi
done
exit $status
