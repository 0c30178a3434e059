#!/usr/bin/env python3
"""The UAV seed paper's figures 5-8 from `rsslam ekf-compare --out DIR`:
camera displacement (position) error and orientation error over time, the
RANSAC hypotheses and the time per frame, 1-point against 5-point RANSAC,
mean over the seeds with the 10-90 percentile band.

    /usr/bin/python3 plot_ekf_comparison.py DIR [--out PREFIX]

Reads DIR/ekf_comparison.csv; writes PREFIX_fig5_position.png,
PREFIX_fig6_orientation.png, PREFIX_fig7_hypotheses.png,
PREFIX_fig8_time.png and PREFIX_all.png (PREFIX defaults to
DIR/ekf_comparison)."""
import argparse
import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

COLUMNS = ["method", "seed", "frame", "t", "position_error_m", "orientation_error_deg", "hypotheses",
           "models", "ransac_ms", "total_ms"]
LABELS = {"one_point": "1-point RANSAC", "five_point": "5-point RANSAC", "none": "no RANSAC"}
COLORS = {"one_point": "tab:blue", "five_point": "tab:red", "none": "tab:gray"}


def read(path):
    """{method: {column: array (seeds x frames)}} and the time axis."""
    if not os.path.exists(path):
        sys.exit(f"{path}: not found (run `rsslam ekf-compare --out DIR` first)")
    runs = {}
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        missing = [c for c in COLUMNS if c not in (reader.fieldnames or [])]
        if missing:
            sys.exit(f"{path}:1: missing columns {', '.join(missing)}")
        for line, row in enumerate(reader, 2):
            try:
                key = (row["method"], int(row["seed"]))
                runs.setdefault(key, []).append({c: float(row[c]) for c in COLUMNS[2:]})
            except ValueError as e:
                sys.exit(f"{path}:{line}: expected numbers ({e})")
    if not runs:
        sys.exit(f"{path}: no rows")
    data = {}
    for (method, _), rows in sorted(runs.items()):
        rows.sort(key=lambda r: r["frame"])
        data.setdefault(method, []).append(rows)
    out = {}
    t = None
    for method, seeds in data.items():
        n = min(len(r) for r in seeds)
        out[method] = {c: np.array([[r[k][c] for k in range(n)] for r in seeds]) for c in COLUMNS[2:]}
        t = out[method]["t"][0] if t is None or len(out[method]["t"][0]) < len(t) else t
    return out, t


def band(ax, t, values, method, ylabel, log=False):
    n = min(len(t), values.shape[1])
    mean = values[:, :n].mean(axis=0)
    lo, hi = np.percentile(values[:, :n], [10, 90], axis=0)
    ax.plot(t[:n], mean, color=COLORS.get(method), label=f"{LABELS.get(method, method)} (mean of {values.shape[0]})")
    ax.fill_between(t[:n], lo, hi, color=COLORS.get(method), alpha=0.2, linewidth=0)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    if log:
        ax.set_yscale("log")
    ax.grid(True, alpha=0.3)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("dir", help="output folder of rsslam ekf-compare")
    parser.add_argument("--out", help="prefix of the figure files (default DIR/ekf_comparison)")
    args = parser.parse_args()
    data, t = read(os.path.join(args.dir, "ekf_comparison.csv"))
    prefix = args.out or os.path.join(args.dir, "ekf_comparison")
    figures = [
        ("fig5_position", "position_error_m", "camera displacement error (m)", False),
        ("fig6_orientation", "orientation_error_deg", "orientation error (deg)", False),
        ("fig7_hypotheses", "hypotheses", "RANSAC hypotheses per frame", True),
        ("fig8_time", "total_ms", "time per frame (ms)", True),
    ]
    fig_all, axes = plt.subplots(2, 2, figsize=(12, 8))
    for (name, column, ylabel, log), ax_all in zip(figures, axes.flat):
        fig, ax = plt.subplots(figsize=(6.5, 4))
        for method, columns in data.items():
            values = columns[column][:, 1:]  # the first frame only initialises
            for target in (ax, ax_all):
                band(target, t[1:], values, method, ylabel, log)
        if column == "total_ms":
            for method, columns in data.items():
                ransac = columns["ransac_ms"][:, 1:]
                for target in (ax, ax_all):
                    target.plot(t[1:1 + ransac.shape[1]], ransac.mean(axis=0), color=COLORS.get(method),
                                linestyle=":", label=f"{LABELS.get(method, method)}: RANSAC stage")
        for target in (ax, ax_all):
            target.legend(fontsize=8)
        ax.set_title(ylabel)
        fig.tight_layout()
        fig.savefig(f"{prefix}_{name}.png", dpi=120)
        plt.close(fig)
        print(f"wrote {prefix}_{name}.png")
    fig_all.suptitle("EKF SLAM on the simulated UAV flight with IMU: 1-point vs 5-point RANSAC")
    fig_all.tight_layout()
    fig_all.savefig(f"{prefix}_all.png", dpi=110)
    print(f"wrote {prefix}_all.png")


if __name__ == "__main__":
    main()
