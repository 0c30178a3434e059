#!/usr/bin/env bash
# The main job: installs what is missing, builds, and runs the demo on worlds
# the simulator makes (no downloaded data needed). Outputs go to out/demo/.
#
# Today the demo renders the ready worlds into standard dataset layouts
# (KITTI stereo for the street, EuRoC stereo + IMU for the room), reads them
# and plots their ground truth; the SLAM runs and their evaluation join it as
# `rsslam run` lands (issue 10).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
BUILD_DIR=${BUILD_DIR:-build}
rsslam="$BUILD_DIR/experiments/rsslam"
out=out/demo
mkdir -p "$out"

echo "== simulate: street canyon, erratic driving, stereo (KITTI layout)"
"$rsslam" simulate experiments/worlds/street_erratic.yaml --out "$out/street_erratic"
echo "== simulate: room with a loop, stereo + IMU (EuRoC layout)"
"$rsslam" simulate experiments/worlds/room_loop.yaml --out "$out/room_loop" --frames 200

echo "== plot"
# Debian's interpreter has python3-matplotlib; a python3 earlier on PATH
# (pyenv, conda) may not.
python=/usr/bin/python3
[[ -x $python ]] || python=python3
"$python" experiments/plots/plot_trajectories.py \
  "$out/street_erratic/poses/00.txt:street_erratic (ground truth)" --plane xy \
  --title "Simulated street, erratic profile" --out "$out/street_erratic.png"
echo "demo outputs in $out/"
