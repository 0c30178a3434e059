#!/usr/bin/env python3
"""Figures and a table from a sweep's summary.csv (`rsslam sweep`):

  a metric against one grid axis (e.g. the particle count), one line per
  value of a second axis (e.g. the proposal), median over the remaining axes'
  repeats (seeds) with the interquartile range; one panel per value of any
  other axis (e.g. the world); and boxplots over the seeds.

    plot_sweep.py SWEEP_DIR --x estimator.fastslam.num_particles \\
        [--group estimator.proposal] [--metric ate_se3.rmse] [--percent-of-path] [--out FIG.png]

Only finished runs count; the table on stdout gives median, IQR and the
number of runs of every cell."""
import argparse
import collections
import csv
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def as_number(text):
    try:
        return float(text)
    except ValueError:
        return None


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("sweep_dir")
    ap.add_argument("--x", required=True, help="grid axis on the x axis")
    ap.add_argument("--group", default="estimator.proposal", help="one line per value")
    ap.add_argument("--metric", default="ate_se3.rmse")
    ap.add_argument("--seed-axis", default="seeds.filter", help="the repeats (median over them)")
    ap.add_argument("--out", default="")
    ap.add_argument("--percent-of-path", action="store_true",
                    help="the metric over the run's path_length, in %% (the issue tables' ATE)")
    args = ap.parse_args()

    path = os.path.join(args.sweep_dir, "summary.csv")
    if not os.path.exists(path):
        sys.exit(f"{path}: not found (run `rsslam sweep` or `rsslam sweep --collect` first)")
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        sys.exit(f"{path}: no runs")
    needed = (args.x, args.group, args.metric, "status") + (("path_length",) if args.percent_of_path else ())
    for key in needed:
        if key not in rows[0]:
            sys.exit(f"{path}: no column '{key}'; columns: {', '.join(rows[0])}")
    columns = list(rows[0])
    axes = columns[1 : columns.index("status")]  # run, <grid axes>, status, <metrics>
    panels_axes = [a for a in axes if a not in (args.x, args.group, args.seed_axis)]

    cells = collections.defaultdict(list)  # (panel, group, x) -> values
    skipped = 0
    for r in rows:
        value = as_number(r[args.metric]) if r["status"] == "finished" else None
        if value is not None and args.percent_of_path:
            path_length = as_number(r["path_length"])
            good = path_length is not None and math.isfinite(path_length) and path_length > 0
            value = 100.0 * value / path_length if good else None
        if value is not None and not math.isfinite(value):
            value = None
        if value is None:
            skipped += 1
            continue
        panel = " ".join(f"{a.split('.')[-1]}={os.path.basename(r[a])}" for a in panels_axes)
        cells[(panel, r[args.group], r[args.x])].append(value)
    if not cells:
        sys.exit(f"{path}: no finished run has {args.metric}"
                 + (" and a positive path_length" if args.percent_of_path else ""))

    panels = sorted({k[0] for k in cells})
    groups = sorted({k[1] for k in cells})
    xs = sorted({k[2] for k in cells}, key=lambda v: (as_number(v) is None, as_number(v) or 0, v))

    label = f"{args.metric} in % of the path" if args.percent_of_path else args.metric
    print(f"{label}: median [IQR] (runs), {skipped} runs without a value left out")
    header = f"{'panel':<28}{args.group.split('.')[-1]:<24}" + "".join(f"{x:>30}" for x in xs)
    print(header)
    for panel in panels:
        for g in groups:
            line = f"{panel[:27]:<28}{g:<24}"
            for x in xs:
                v = cells.get((panel, g, x))
                if v:
                    q1, q2, q3 = np.percentile(v, [25, 50, 75])
                    line += f"{q2:.4f} [{q1:.4f}, {q3:.4f}] n={len(v)}".rjust(30)
                else:
                    line += f"{'-':>30}"
            print(line)

    if not args.out:
        return
    fig, axs = plt.subplots(2, len(panels), figsize=(6 * len(panels), 9), squeeze=False)
    numeric_x = all(as_number(x) is not None for x in xs)
    for col, panel in enumerate(panels):
        ax, box = axs[0, col], axs[1, col]
        for g in groups:
            pts = [(x, cells[(panel, g, x)]) for x in xs if (panel, g, x) in cells]
            if not pts:
                continue
            xv = [as_number(x) if numeric_x else xs.index(x) for x, _ in pts]
            med = [np.median(v) for _, v in pts]
            lo = [np.percentile(v, 25) for _, v in pts]
            hi = [np.percentile(v, 75) for _, v in pts]
            ax.plot(xv, med, "o-", label=g)
            ax.fill_between(xv, lo, hi, alpha=0.2)
        if numeric_x:
            ax.set_xscale("log")
        else:
            ax.set_xticks(range(len(xs)), xs)
        ax.set_xlabel(args.x)
        ax.set_ylabel(label)
        ax.set_title(panel or "all runs")
        ax.legend(fontsize=8)
        data = [sum((cells.get((panel, g, x), []) for x in xs), []) for g in groups]
        box.boxplot(data, labels=groups)
        box.set_ylabel(label)
        box.set_title("over all seeds and " + args.x.split(".")[-1])
        box.tick_params(axis="x", labelsize=7, rotation=20)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
