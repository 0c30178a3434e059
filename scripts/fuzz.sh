#!/usr/bin/env bash
# Builds the libFuzzer targets (tests/fuzz/, one a parser: KITTI calib / times
# / poses, EuRoC csv and sensor.yaml, TUM lists and ground truth, trajectory
# files, experiment configs, world files, JSON, vocabulary files) with clang,
# ASan and UBSan, and gives each a short, seeded run.
#
#   scripts/fuzz.sh [SECONDS] [TARGET ...]
#
#   SECONDS  per target (default 60); TARGETs default to all (names: the
#            folders of tests/fuzz/corpus/, or `build-fuzz/tests/fuzz/fuzz_make_seeds --list`)
#   FUZZ_BUILD_DIR  build folder (default: build-fuzz)
#   FUZZ_OUT        working corpora and crash inputs (default: out/fuzz)
#   FUZZ_NO_BUILD=1 run the targets already built, without configuring or building
#
# Each run is `-seed=1 -max_total_time=SECONDS`, seeded from
# tests/fuzz/corpus/TARGET/ (hand-written files), the inputs made by
# fuzz_make_seeds (trained vocabularies), experiments/worlds/ for `world`, and
# the regression inputs; new inputs go to FUZZ_OUT/TARGET/corpus/. A crash,
# hang (> 10 s) or allocation over 2 GB leaves its input in FUZZ_OUT/TARGET/
# and the script exits non-zero after trying every target. Replay one with
#   build-fuzz/tests/fuzz/fuzz_TARGET FILE
# and keep it as tests/fuzz/regressions/TARGET/NAME once fixed
# (tests/fuzz_regressions_test.cc replays that folder in the normal suite).
#
# The project's own packages come from scripts/setup.sh (run it first); this
# script adds what only fuzzing needs.
set -euo pipefail
cd "$(dirname "$0")/.."

seconds=${1:-60}
if [[ $# -gt 0 ]]; then shift; fi
if ! [[ $seconds =~ ^[0-9]+$ ]] || ((seconds < 1)); then
  echo "usage: scripts/fuzz.sh [SECONDS] [TARGET ...]" >&2
  exit 2
fi

PACKAGES=(clang libclang-rt-14-dev)
missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if ((${#missing[@]})); then
  if [[ $(id -u) -eq 0 ]]; then
    echo "fuzz: installing ${missing[*]}"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}"
  else
    echo "fuzz: missing Debian packages; run as root:" >&2
    echo "  sudo apt-get install -y --no-install-recommends ${missing[*]}" >&2
    exit 1
  fi
fi

build=${FUZZ_BUILD_DIR:-build-fuzz}
out=${FUZZ_OUT:-out/fuzz}
jobs=$(nproc 2>/dev/null || echo 2)
if [[ ${FUZZ_NO_BUILD:-0} != 1 ]]; then
  launcher=()
  if command -v ccache > /dev/null; then launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache); fi
  # -O1 -g with assertions on: the usual libFuzzer build. Tests and
  # benchmarks are not needed here.
  cmake -S . -B "$build" -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=Debug \
    -DCMAKE_CXX_FLAGS_DEBUG="-O1 -g" -DRSSLAM_FUZZ=ON -DRSSLAM_BUILD_TESTS=OFF \
    -DRSSLAM_BUILD_BENCHMARKS=OFF "${launcher[@]}" > "$build.configure.log" 2>&1 || {
    cat "$build.configure.log" >&2
    echo "fuzz: configure failed (run scripts/setup.sh first?)" >&2
    exit 1
  }
  cmake --build "$build" --target fuzz_all -j "$jobs"
fi

bin="$build/tests/fuzz"
if (($#)); then targets=("$@"); else mapfile -t targets < <("$bin/fuzz_make_seeds" --list); fi
seeds="$out/generated-seeds"
rm -rf "$seeds"
"$bin/fuzz_make_seeds" "$seeds"

failed=()
for t in "${targets[@]}"; do
  [[ -x $bin/fuzz_$t ]] || { echo "fuzz: no target '$t'" >&2; exit 2; }
  mkdir -p "$out/$t/corpus"
  dirs=("$out/$t/corpus")
  for d in "tests/fuzz/corpus/$t" "$seeds/$t" "tests/fuzz/regressions/$t"; do
    [[ -d $d ]] && dirs+=("$d")
  done
  [[ $t == world ]] && dirs+=(experiments/worlds)
  [[ $t == experiment_config && -d experiments/configs ]] && dirs+=(experiments/configs)
  echo "== fuzz $t: ${seconds} s"
  if "$bin/fuzz_$t" -seed=1 -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
      -print_final_stats=1 -artifact_prefix="$out/$t/" "${dirs[@]}" > "$out/$t/log.txt" 2>&1; then
    grep -E "stat::number_of_executed_units|stat::new_units_added" "$out/$t/log.txt" | tr '\n' ' '
    echo
  else
    echo "fuzz $t: FOUND A PROBLEM; log in $out/$t/log.txt, input(s):" >&2
    ls "$out/$t"/{crash,timeout,oom,leak}-* 2>/dev/null >&2 || true
    grep -m1 -E "ERROR|escaped|runtime error" "$out/$t/log.txt" >&2 || true
    failed+=("$t")
  fi
done
if ((${#failed[@]})); then
  echo "fuzz: problems in ${failed[*]}" >&2
  exit 1
fi
echo "fuzz: ${#targets[@]} targets, ${seconds} s each, no crash, hang or leak"
