#!/usr/bin/env python3
"""Before/after figures of the RGB-D graph SLAM on the loop world (issue 9,
like Munoz et al.'s figures 4 and 5): the trajectory from odometry alone and
after the pose graph with loop closure, against the ground truth, and the
voxel map built at the odometry poses and at the optimised poses.

    plot_rgbd_graph.py DIR [--out PREFIX] [--slice ZMIN ZMAX]

DIR is what `rsslam bench rgbd_loop` writes ($RSSLAM_BENCH_OUT, default
./bench_rgbd_loop): groundtruth.tum, odometry.tum, graph.tum, loop_edges.csv,
map_odometry.ply, map_graph.ply (binary or ASCII PLY with x y z red green blue
count). Writes PREFIX_trajectory.png and PREFIX_map.png (PREFIX defaults to
DIR/rgbd_graph)."""
import argparse
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from plot_io import read_tum  # noqa: E402


def read_ply(path):
    """Vertices of a PLY point cloud as (xyz float array, rgb uint8 array, count array)."""
    with open(path, "rb") as f:
        if f.readline().strip() != b"ply":
            sys.exit(f"{path}:1: not a PLY file")
        fmt, count, props = None, None, []
        line_no = 1
        while True:
            line = f.readline()
            line_no += 1
            if not line:
                sys.exit(f"{path}: header without end_header")
            words = line.decode("ascii", "replace").split()
            if not words:
                continue
            if words[0] == "format":
                fmt = words[1]
            elif words[0] == "element" and words[1] == "vertex":
                count = int(words[2])
            elif words[0] == "property":
                props.append((words[2], words[1]))
            elif words[0] == "end_header":
                break
        types = {"float": "<f4", "uchar": "u1", "uint": "<u4", "double": "<f8", "int": "<i4"}
        try:
            dtype = np.dtype([(name, types[t]) for name, t in props])
        except KeyError as e:
            sys.exit(f"{path}: unsupported PLY property type {e}")
        if fmt == "binary_little_endian":
            data = np.frombuffer(f.read(count * dtype.itemsize), dtype=dtype, count=count)
        elif fmt == "ascii":
            raw = np.loadtxt(f, ndmin=2, max_rows=count)
            data = np.zeros(count, dtype=dtype)
            for i, (name, _) in enumerate(props):
                data[name] = raw[:, i]
        else:
            sys.exit(f"{path}: unsupported PLY format {fmt}")
    for name in ("x", "y", "z"):
        if name not in data.dtype.names:
            sys.exit(f"{path}: vertices without '{name}'")
    xyz = np.stack([data["x"], data["y"], data["z"]], axis=1)
    if all(c in data.dtype.names for c in ("red", "green", "blue")):
        rgb = np.stack([data["red"], data["green"], data["blue"]], axis=1)
    else:
        rgb = np.full((count, 3), 128, np.uint8)
    n = data["count"] if "count" in data.dtype.names else np.ones(count)
    return xyz, rgb, n


def ate(ref, est):
    return float(np.sqrt(np.mean(np.sum((ref[:, 1:4] - est[:, 1:4]) ** 2, axis=1))))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dir")
    parser.add_argument("--out", default=None, help="output prefix (default DIR/rgbd_graph)")
    parser.add_argument("--slice", nargs=2, type=float, default=[0.3, 2.6], metavar=("ZMIN", "ZMAX"),
                        help="height band of the map's top view (m)")
    args = parser.parse_args()
    d = args.dir
    out = args.out or os.path.join(d, "rgbd_graph")
    for name in ("groundtruth.tum", "odometry.tum", "graph.tum", "map_odometry.ply", "map_graph.ply"):
        if not os.path.exists(os.path.join(d, name)):
            sys.exit(f"{os.path.join(d, name)}: missing (run `rsslam bench rgbd_loop` first)")
    gt = read_tum(os.path.join(d, "groundtruth.tum"))
    odo = read_tum(os.path.join(d, "odometry.tum"))
    graph = read_tum(os.path.join(d, "graph.tum"))
    if not (len(gt) == len(odo) == len(graph)):
        sys.exit(f"{d}: trajectories differ in length ({len(gt)}, {len(odo)}, {len(graph)})")
    loops = []
    edges_path = os.path.join(d, "loop_edges.csv")
    if os.path.exists(edges_path):
        with open(edges_path) as f:
            next(f, None)
            for line in f:
                a, b, _ = line.strip().split(",")
                loops.append((int(a), int(b)))

    fig = plt.figure(figsize=(16, 5.5))
    ax_odo = fig.add_subplot(1, 3, 1)
    ax_graph = fig.add_subplot(1, 3, 2, sharex=ax_odo, sharey=ax_odo)
    ax_err = fig.add_subplot(1, 3, 3)
    for ax, est, title in ((ax_odo, odo, "odometry alone"), (ax_graph, graph, "pose graph with loop closure")):
        ax.plot(gt[:, 1], gt[:, 2], "k-", linewidth=1, label="ground truth")
        ax.plot(est[:, 1], est[:, 2], "-", color="tab:red" if est is odo else "tab:blue",
                linewidth=1.5, label=f"estimate (ATE {100 * ate(gt, est):.2f} cm, unaligned)")
        if est is graph:
            for a, b in loops[:: max(1, len(loops) // 60)]:
                ax.plot([est[a, 1], est[b, 1]], [est[a, 2], est[b, 2]], "-", color="tab:green",
                        linewidth=0.6, alpha=0.7)
            if loops:
                ax.plot([], [], "-", color="tab:green", label=f"loop edges ({len(loops)})")
        ax.plot(gt[0, 1], gt[0, 2], "ko", markersize=4)
        ax.set_title(title)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_aspect("equal", adjustable="box")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="center", fontsize=8)
    frames = np.arange(len(gt))
    for est, label, colour in ((odo, "odometry alone", "tab:red"), (graph, "pose graph", "tab:blue")):
        err = np.linalg.norm(est[:, 1:4] - gt[:, 1:4], axis=1)
        ax_err.plot(frames, 100 * err, "-", color=colour, label=label)
    for a, b in loops:
        ax_err.axvline(b, color="tab:green", alpha=0.05)
    ax_err.set_xlabel("frame")
    ax_err.set_ylabel("position error, unaligned [cm]")
    ax_err.set_title("error along the run (green: frames closing a loop)")
    ax_err.grid(True, alpha=0.3)
    ax_err.legend(fontsize=8)
    fig.suptitle("RGB-D graph SLAM (Munoz et al.) on the rendered loop world")
    fig.tight_layout()
    fig.savefig(out + "_trajectory.png", dpi=130)
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(12, 5.5), sharex=True, sharey=True)
    for ax, name, title in ((axes[0], "map_odometry.ply", "voxel map at the odometry poses"),
                            (axes[1], "map_graph.ply", "voxel map at the optimised poses")):
        xyz, rgb, _ = read_ply(os.path.join(d, name))
        keep = (xyz[:, 2] >= args.slice[0]) & (xyz[:, 2] <= args.slice[1])
        ax.scatter(xyz[keep, 0], xyz[keep, 1], s=0.3, c=rgb[keep] / 255.0, marker=".", linewidths=0)
        ax.plot(graph[:, 1], graph[:, 2], "-", color="tab:blue", linewidth=0.8)
        ax.set_title(f"{title} ({len(xyz)} voxels)")
        ax.set_xlabel("x [m]")
        ax.set_aspect("equal", adjustable="box")
    axes[0].set_ylabel("y [m]")
    fig.suptitle(f"voxel maps, top view of z in [{args.slice[0]}, {args.slice[1]}] m")
    fig.tight_layout()
    fig.savefig(out + "_map.png", dpi=130)
    plt.close(fig)
    print(f"wrote {out}_trajectory.png and {out}_map.png")


if __name__ == "__main__":
    main()
