#!/usr/bin/env python3
"""The figures of one or more `rsslam run` folders, side by side:

  top view of the trajectory against the ground truth (aligned as the
  metrics are: SE(3), or Sim(3) with --sim3 for monocular runs), position
  error over time, ESS / N over time, and the mean time per frame by stage.

    plot_run.py RUN_DIR[:LABEL] ... --out FIG.png [--plane xy|xz] [--sim3] [--title T]

Reads trajectory.tum, ground_truth.tum, steps.csv and timings.csv only, so
the figures can be regenerated from the outputs at any time."""
import argparse
import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from plot_io import read_tum  # noqa: E402


def read_csv(path):
    if not os.path.exists(path):
        return None
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return rows or None


def column(rows, name):
    out = []
    for r in rows:
        try:
            out.append(float(r[name]))
        except (KeyError, ValueError):
            out.append(np.nan)
    return np.array(out)


def umeyama(src, dst, with_scale):
    """Sim(3) / SE(3) least-squares alignment of src onto dst (Umeyama 1991)."""
    mu_s, mu_d = src.mean(0), dst.mean(0)
    xs, xd = src - mu_s, dst - mu_d
    cov = xd.T @ xs / len(src)
    u, d, vt = np.linalg.svd(cov)
    s = np.eye(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0:
        s[2, 2] = -1
    r = u @ s @ vt
    scale = np.trace(np.diag(d) @ s) / xs.var(0).sum() if with_scale else 1.0
    t = mu_d - scale * r @ mu_s
    return lambda p: scale * (r @ p.T).T + t


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("runs", nargs="+", help="RUN_DIR or RUN_DIR:LABEL")
    ap.add_argument("--out", required=True)
    ap.add_argument("--plane", default="xy", choices=["xy", "xz"])
    ap.add_argument("--sim3", action="store_true", help="align with scale (monocular)")
    ap.add_argument("--title", default="")
    args = ap.parse_args()

    fig, axes = plt.subplots(2, 2, figsize=(12, 9))
    top, err, ess, timing = axes[0, 0], axes[0, 1], axes[1, 0], axes[1, 1]
    axis = {"xy": (0, 1), "xz": (0, 2)}[args.plane]
    stage_means = []
    truth_drawn = False
    for spec in args.runs:
        run, _, label = spec.partition(":")
        label = label or os.path.basename(os.path.normpath(run))
        est = read_tum(os.path.join(run, "trajectory.tum"))
        gt_path = os.path.join(run, "ground_truth.tum")
        t = est[:, 0] - est[0, 0]
        p = est[:, 1:4]
        if os.path.exists(gt_path):
            gt = read_tum(gt_path)
            if len(gt) != len(est):
                sys.exit(f"{run}: trajectory.tum and ground_truth.tum differ in length")
            p = umeyama(p, gt[:, 1:4], args.sim3)(p)
            if not truth_drawn:
                top.plot(gt[:, 1 + axis[0]], gt[:, 1 + axis[1]], "k--", lw=1.5, label="ground truth")
                truth_drawn = True
            err.plot(t, np.linalg.norm(p - gt[:, 1:4], axis=1), label=label)
        top.plot(p[:, axis[0]], p[:, axis[1]], lw=1.2, label=label)
        steps = read_csv(os.path.join(run, "steps.csv"))
        # FastSLAM's ESS / N; the EKF and the RGB-D graph have no particles,
        # so their RANSAC inlier ratio takes the panel.
        quantity = next((q for q in ("ess_ratio", "inlier_ratio") if steps and q in steps[0]), None)
        if quantity:
            ts = column(steps, "timestamp")
            suffix = "" if quantity == "ess_ratio" else " (inlier ratio)"
            ess.plot(ts - ts[0], column(steps, quantity), lw=0.8, label=label + suffix)
        timings = read_csv(os.path.join(run, "timings.csv"))
        if timings:
            names = [k for k in timings[0] if k.endswith("_ms") and k not in ("frame_ms",
                                                                              "frontend_ms",
                                                                              "estimator_ms")]
            stage_means.append((label, {k[:-3]: np.nanmean(column(timings, k)) for k in names}))

    top.set_title("top view" + (" (Sim(3)-aligned)" if args.sim3 else " (SE(3)-aligned)"))
    top.set_xlabel(f"{args.plane[0]} [m]")
    top.set_ylabel(f"{args.plane[1]} [m]")
    top.axis("equal")
    top.legend(fontsize=8)
    err.set_title("position error after alignment")
    err.set_xlabel("t [s]")
    err.set_ylabel("[m]")
    err.legend(fontsize=8)
    ess.set_title("ESS / N before resampling (FastSLAM) or inlier ratio")
    ess.set_xlabel("t [s]")
    ess.set_ylim(0, 1.05)
    ess.legend(fontsize=8)
    if stage_means:
        stages = [s for s in stage_means[0][1] if any(m[1].get(s, 0) > 0.01 for m in stage_means)]
        bottom = np.zeros(len(stage_means))
        for s in stages:
            values = np.array([m[1].get(s, 0.0) for m in stage_means])
            timing.bar(range(len(stage_means)), values, bottom=bottom, label=s)
            bottom += values
        timing.set_xticks(range(len(stage_means)), [m[0] for m in stage_means], fontsize=8)
        timing.set_ylabel("mean ms per frame")
        timing.set_title("time per frame by stage")
        timing.legend(fontsize=7)
    if args.title:
        fig.suptitle(args.title)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
