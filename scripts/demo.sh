#!/usr/bin/env bash
# The main job: installs what is missing, builds, and runs the demo on a world
# the simulator makes (no downloaded data needed). Outputs go to out/demo/.
#
# RS-SLAM on the rendered street canyon (experiments/worlds/street_erratic.yaml,
# erratic driving, 151 frames at 640x480): stereo with the 3-point RANSAC
# proposal and monocular with the 5-point one (as the paper, and with
# map_update: the hypotheses updated by each particle's landmarks), 50
# particles each, through the whole pipeline (render -> ORB frontend ->
# FastSLAM). Then the metrics and the figures (trajectory against ground
# truth, error and ESS over time, time per stage).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
BUILD_DIR=${BUILD_DIR:-build}
rsslam="$BUILD_DIR/experiments/rsslam"
out=out/demo
mkdir -p "$out"

echo "== RS-SLAM stereo (rs_stereo_3pt) on the simulated street"
"$rsslam" run experiments/configs/demo_street_stereo.yaml --out "$out/street_stereo"
echo "== RS-SLAM monocular (rs_mono_5pt) on the same street"
"$rsslam" run experiments/configs/demo_street_mono.yaml --out "$out/street_mono"
echo "== the same, the hypotheses updated by each particle's map (map_update)"
"$rsslam" run experiments/configs/demo_street_mono_map_update.yaml --out "$out/street_mono_map_update"

# Debian's interpreter has python3-matplotlib; a python3 earlier on PATH
# (pyenv, conda) may not.
python=/usr/bin/python3
[[ -x $python ]] || python=python3
echo "== metrics"
"$python" - "$out" <<'PY'
import json, sys
print(f"{'run':<24}{'frames':>8}{'ATE SE3 [m]':>13}{'ATE Sim3 [m]':>14}{'drift %':>9}{'fps':>7}")
for run in ("street_stereo", "street_mono", "street_mono_map_update"):
    m = json.load(open(f"{sys.argv[1]}/{run}/metrics.json"))
    get = lambda k: m.get(k, {}).get("rmse", float("nan"))
    print(f"{run:<24}{m['frames']:>8}{get('ate_se3'):>13.3f}{get('ate_sim3'):>14.3f}"
          f"{m.get('drift_percent', float('nan')):>9.2f}{m['fps']:>7.1f}")
PY
echo "== plots"
"$python" experiments/plots/plot_run.py "$out/street_stereo:rs_stereo_3pt" \
  --title "RS-SLAM stereo, simulated street (erratic)" --out "$out/street_stereo.png"
"$python" experiments/plots/plot_run.py "$out/street_mono:rs_mono_5pt" --sim3 \
  --title "RS-SLAM monocular, simulated street (erratic)" --out "$out/street_mono.png"
"$python" experiments/plots/plot_run.py "$out/street_mono_map_update:rs_mono_5pt, map_update" --sim3 \
  --title "RS-SLAM monocular with map_update, simulated street (erratic)" --out "$out/street_mono_map_update.png"
echo "demo outputs in $out/"
