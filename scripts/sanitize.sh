#!/usr/bin/env bash
# The `unit` tests under AddressSanitizer and UndefinedBehaviorSanitizer (what
# .ci/run runs after the main tests): configures build-asan/ with
# -DTELEINTENT_SANITIZE=ON (the project's code instrumented, -O1 with line
# tables; libtorch, HDF5 and OpenBLAS are not), builds the test binary and the
# corpus replays, and runs `ctest -L unit` there. A finding fails the test:
# UBSan aborts (-fno-sanitize-recover), ASan and LeakSanitizer exit non-zero.
#   scripts/sanitize.sh               build, then run the unit label
#   scripts/sanitize.sh -R core       extra arguments go to ctest
# No suppressions: LeakSanitizer, ASan and UBSan report nothing in the unit
# label today (third-party code could be suppressed; the project's never).
# Uses the compiler of the main build (g++; its libasan and libubsan come with
# gcc-12). SANITIZE_BUILD_DIR overrides the folder.
set -euo pipefail
cd "$(dirname "$0")/.."
B=${SANITIZE_BUILD_DIR:-build-asan}
# No ROS here: the unit label has no ROS test, and the ROS message decoder is
# covered by the fuzz_replay_ros_decode corpus replay (unit), which compiles it.
cmake -S . -B "$B" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1" \
  -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g1" -DTELEINTENT_SANITIZE=ON -DTELEINTENT_ROS=OFF \
  -DPython3_EXECUTABLE=/usr/bin/python3 >/dev/null
cmake --build "$B" --target teleintent_tests fuzz_replay_config fuzz_replay_stdin fuzz_replay_csv \
  fuzz_replay_ros_decode fuzz_replay_episode -j "$(nproc)"
# The binary must really carry both runtimes (a cached configure without the option would not).
# (ldd's output is read whole: `ldd | grep -q` fails under pipefail when grep stops reading early.)
libs=$(ldd "$B/tests/teleintent_tests")
for rt in libasan libubsan; do
  [[ "$libs" == *"$rt"* ]] || { echo "sanitize.sh: $B/tests/teleintent_tests is not linked with $rt" >&2; exit 1; }
done
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=0:halt_on_error=1:strict_string_checks=1:detect_stack_use_after_return=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
cd "$B"
ctest --output-on-failure -j "$(nproc)" -L unit "$@"
