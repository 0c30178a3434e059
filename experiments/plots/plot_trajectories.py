#!/usr/bin/env python3
"""Top view (x-y or x-z) of one or more trajectories, as written by rsslam
(TUM 'timestamp tx ty tz qx qy qz qw', or KITTI 12 values a line).

    plot_trajectories.py FILE[:LABEL] ... --out FIG.png [--plane xz] [--title T]

The format is detected per file from its column count."""
import argparse
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def read_positions(path):
    rows = []
    with open(path) as f:
        for number, line in enumerate(f, 1):
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            values = line.replace(",", " ").split()
            try:
                rows.append([float(v) for v in values])
            except ValueError:
                sys.exit(f"{path}:{number}: expected numbers, got '{line[:60]}'")
    if not rows:
        sys.exit(f"{path}: no poses")
    width = len(rows[0])
    if any(len(r) != width for r in rows):
        sys.exit(f"{path}: rows have different column counts")
    data = np.array(rows)
    if width == 12:  # KITTI: row-major 3x4 [R | t]
        return data[:, [3, 7, 11]]
    if width == 8:  # TUM
        return data[:, 1:4]
    sys.exit(f"{path}: expected 8 (TUM) or 12 (KITTI) columns, found {width}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="+", help="FILE or FILE:LABEL")
    parser.add_argument("--out", required=True)
    parser.add_argument("--plane", default="xy", choices=["xy", "xz", "yz"])
    parser.add_argument("--title", default="")
    args = parser.parse_args()
    axes = {"x": 0, "y": 1, "z": 2}
    a, b = axes[args.plane[0]], axes[args.plane[1]]
    fig, ax = plt.subplots(figsize=(6, 5))
    for spec in args.files:
        path, _, label = spec.partition(":")
        p = read_positions(path)
        ax.plot(p[:, a], p[:, b], label=label or path, linewidth=1.5)
        ax.plot(p[0, a], p[0, b], "ko", markersize=4)
    ax.set_xlabel(f"{args.plane[0]} [m]")
    ax.set_ylabel(f"{args.plane[1]} [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend()
    if args.title:
        ax.set_title(args.title)
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
