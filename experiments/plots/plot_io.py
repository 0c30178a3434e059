"""Readers shared by the plot scripts of experiments/plots/ (each script's
folder is on sys.path when it runs, so `from plot_io import read_tum`)."""
import sys

import numpy as np


def read_tum(path):
    """A TUM trajectory (timestamp tx ty tz qx qy qz qw) as an (N, 8) array;
    exits naming the file and line on anything else."""
    rows = []
    with open(path) as f:
        for number, line in enumerate(f, 1):
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            values = line.split()
            if len(values) != 8:
                sys.exit(f"{path}:{number}: expected 8 columns (TUM), found {len(values)}")
            try:
                rows.append([float(v) for v in values])
            except ValueError:
                sys.exit(f"{path}:{number}: expected numbers, got '{line[:60]}'")
    if not rows:
        sys.exit(f"{path}: no poses")
    return np.array(rows)
