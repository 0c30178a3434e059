#!/usr/bin/env bash
# The whole test suite built with AddressSanitizer + UndefinedBehaviorSanitizer
# (RSSLAM_SANITIZE, -fno-sanitize-recover: UB aborts), Debug with -O1 so
# assertions stay on and the build stays affordable:
#
#   scripts/sanitize.sh [CTEST_ARGS...]      e.g. scripts/sanitize.sh -R Ekf
#
# SANITIZE_BUILD_DIR (default build-asan). LeakSanitizer stays on: a leak in
# our code is a bug. install_consumer is left out: it links the installed,
# instrumented static libraries into an uninstrumented consumer, which cannot
# work; the release suite (scripts/test.sh) runs it.
#
# Not part of .ci/run: measured on this 2-core machine the cold build costs
# about 2900 CPU-seconds, 2.9 times the release build (UBSan roughly doubles
# the Eigen-heavy files), which would take CI well past its 30-minute budget;
# tests/fuzz/README.md ("Sanitizer pass") has the numbers.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
san=${SANITIZE_BUILD_DIR:-build-asan}
launcher=()
if command -v ccache > /dev/null; then launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache); fi
cmake -S . -B "$san" -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG=-O1 -DRSSLAM_SANITIZE=ON \
  "${launcher[@]}" > "$san.configure.log" 2>&1 || { cat "$san.configure.log" >&2; exit 1; }
jobs=$(nproc 2>/dev/null || echo 2)
export ASAN_OPTIONS=detect_leaks=1:check_initialization_order=1:strict_init_order=1:strict_string_checks=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
cmake --build "$san" -j "$jobs"
ctest --test-dir "$san" --output-on-failure -j "$jobs" -E '^install_consumer$' "$@"
