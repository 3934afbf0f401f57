#!/usr/bin/env bash
# Every test tier, in order; stops at the first failing one (what .ci/run runs):
#   1. scripts/setup.sh, then every test of the Release build (ctest, build/)
#   2. the ASan + UBSan subset (scripts/sanitize.sh address, build-asan/)
#   3. the TSan subset (scripts/sanitize.sh thread, build-tsan/)
#   4. each libFuzzer target for 20 s from its seed corpus (scripts/fuzz.sh, build-fuzz/)
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$here"

tier() {
  local start=$SECONDS
  echo "=== insitu test tier: $*"
  "$@"
  echo "=== insitu test tier done in $((SECONDS - start)) s: $*"
}
tier scripts/setup.sh
tier ctest --test-dir build --output-on-failure -j"$(nproc)"
tier scripts/sanitize.sh address
tier scripts/sanitize.sh thread
tier scripts/fuzz.sh "${INSITU_FUZZ_SECONDS:-20}"
