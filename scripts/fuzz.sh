#!/usr/bin/env bash
# libFuzzer targets of the parsers (tests/fuzz/README.md), built with clang,
# AddressSanitizer and UndefinedBehaviorSanitizer in build-fuzz/.
#   scripts/fuzz.sh --replay                 replay the committed corpus once (what .ci/run does)
#   scripts/fuzz.sh --seconds 600 [TARGET..] explore N seconds per target (default all five)
#   scripts/fuzz.sh --seconds 60 --merge     ... and merge new coverage into tests/fuzz/corpus/
# Targets: config stdin csv ros_decode episode. Crashes go to
# build-fuzz/crashes/<target>-*; commit each as a regression input under
# tests/fuzz/corpus/<target>/ once fixed. Needs clang-14 and libclang-rt-14-dev
# (scripts/setup.sh installs them).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=0; replay=0; merge=0; targets=()
while [ $# -gt 0 ]; do
  case "$1" in
    --replay) replay=1; shift ;;
    --seconds) seconds=$2; shift 2 ;;
    --merge) merge=1; shift ;;
    -h|--help) sed -n '2,11p' "$0"; exit 0 ;;
    -*) echo "fuzz.sh: unknown option '$1' (expected --replay, --seconds N, --merge)" >&2; exit 2 ;;
    *) targets+=("$1"); shift ;;
  esac
done
all=(config stdin csv ros_decode episode)
[ ${#targets[@]} -gt 0 ] || targets=("${all[@]}")
for t in "${targets[@]}"; do
  [[ " ${all[*]} " == *" $t "* ]] || { echo "fuzz.sh: unknown target '$t' (expected one of: ${all[*]})" >&2; exit 2; }
done
[ "$replay" = 1 ] || [ "$seconds" -gt 0 ] || { echo "fuzz.sh: give --replay or --seconds N" >&2; exit 2; }
CXX=${FUZZ_CXX:-clang++-14}; CC=${FUZZ_CC:-clang-14}
command -v "$CXX" >/dev/null || { echo "fuzz.sh: $CXX not found (scripts/setup.sh installs clang-14)" >&2; exit 2; }

B=${FUZZ_BUILD_DIR:-build-fuzz}
cmake -S . -B "$B" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_C_COMPILER="$CC" -DCMAKE_CXX_COMPILER="$CXX" \
  -DTELEINTENT_FUZZ=ON -DPython3_EXECUTABLE=/usr/bin/python3 >/dev/null
cmake --build "$B" --target fuzz_all -j "$(nproc)"
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
status=0
for t in "${targets[@]}"; do
  bin="$B/tests/fuzz/fuzz_$t" seeds="tests/fuzz/corpus/$t"
  if [ "$replay" = 1 ]; then
    # every committed input once, fixed seed, no exploration
    "$bin" -runs=0 -seed=1 "$seeds" 2>"$B/replay_$t.log" || { echo "[fuzz] $t: replay FAILED ($B/replay_$t.log)"; status=1; continue; }
    echo "[fuzz] $t: replayed $(find "$seeds" -type f | wc -l) inputs: $(grep -o 'cov: [0-9]* ft: [0-9]*' "$B/replay_$t.log" | tail -1 || true)"
  fi
  if [ "$seconds" -gt 0 ]; then
    mkdir -p "$B/corpus/$t" "$B/crashes"
    "$bin" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=4096 -print_final_stats=1 \
      -artifact_prefix="$B/crashes/$t-" "$B/corpus/$t" "$seeds" 2>"$B/fuzz_$t.log" || status=1
    cov=$(grep -o 'cov: [0-9]* ft: [0-9]*' "$B/fuzz_$t.log" | tail -1 || true)
    execs=$(grep -o 'stat::number_of_executed_units: [0-9]*' "$B/fuzz_$t.log" | grep -o '[0-9]*$' || true)
    rate=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$B/fuzz_$t.log" | grep -o '[0-9]*$' || true)
    crashes=$(find "$B/crashes" -name "$t-*" | wc -l)
    echo "[fuzz] $t: up to ${seconds} s, ${execs:-0} executions (${rate:-0} /s), ${cov:-no coverage line}, crash files: $crashes"
    if [ "$merge" = 1 ]; then "$bin" -merge=1 "$seeds" "$B/corpus/$t" 2>>"$B/fuzz_$t.log"; fi
  fi
done
exit $status
