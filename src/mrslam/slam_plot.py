"""Figure of one slam_offline run: the map with the corrected path, and the filter along the log.

``plot_slam_run OUT_DIR [--relations FILE] [--png PATH]`` reads what ``slam_offline`` wrote in
OUT_DIR (``map.yaml``/``map.pgm``, ``trajectory.txt``, ``updates.tsv``, ``stats.json``) and
writes ``OUT_DIR/run.png``:

* the title names the log (``stats.json`` ``log``; the folder's name when there is none);
* left, the map (map_server shades, x and y in metres) with the trajectory drawn over it,
  coloured by scan index of the log (the colour bar; the same index as the right panels' x
  axis); with
  ``--relations`` (Kuemmerle et al. 2009 relations of the log), the relations whose translational
  error exceeds ``--bad-relation`` metres are drawn as red segments between their two poses:
  that is where a loop did not close;
* right, per filter update: Neff / particles and the resamplings; the best particle's scan-match
  score ratio; the share of its obstacles that fall in well-observed free space of its own map
  and the share of its beams that pass through a mapped wall (``updates.tsv``); the lost-track
  episodes of ``stats.json`` shaded red on every panel, its map-conflict warnings orange on the
  last (both in the panels' legends when there are some).

Only matplotlib (Agg) and numpy; no ROS.
"""

import argparse
import csv
import json
import math
import os
import sys

import numpy as np

from mrslam import mapio, relations


def load_updates(path):
    """Rows of updates.tsv as a dict of numpy arrays (empty arrays when there is none)."""
    with open(path) as f:
        rows = list(csv.DictReader(f, delimiter="\t"))
    keys = ("scan", "stamp", "neff", "score_ratio", "supported_hits", "conflicting_hits",
            "conflict_ratio", "crossing_beams", "beams", "resampled", "wide_search_moved")
    # a column this version does not write (older files) reads as NaN: nothing is drawn
    return {k: np.array([float(r[k]) if r.get(k) not in (None, "") else math.nan for r in rows], dtype=float)
            for k in keys}


def _episodes(stats, key="lost_track_intervals"):
    """(start_scan, end_scan or None) of each episode of stats.json's @p key list."""
    return [(e["start_scan"], e.get("end_scan")) for e in stats.get(key) or []]


def run_title(out_dir, stats):
    """The figure's name of a run: the log's file name (stats.json ``log``), else the folder's."""
    log = stats.get("log")
    if isinstance(log, str):
        name = os.path.basename(os.path.normpath(log)) if log.strip() else ""
        if name and name not in (".", "-"):
            return name
    return os.path.basename(os.path.normpath(out_dir))


LOST_TRACK_LABEL = "lost track (stats.json)"
MAP_CONFLICT_LABEL = "map-conflict warning (stats.json)"
PATH_COLOUR_LABEL = "path: scan index of the log (as on the right)"


def build_figure(out_dir, relations_path=None, bad_relation=0.2):
    """The figure of plot_run (a matplotlib Figure, not saved); raises as plot_run."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Patch
    from mpl_toolkits.axes_grid1 import make_axes_locatable

    grid = mapio.load_map(os.path.join(out_dir, "map.yaml"))
    # the path in the file's order: one pose per scan of the log, row = scan index (the
    # timestamps of some logs jitter backwards, so sorting by them would reorder scans);
    # sorted by time for the relations
    path = relations.load_trajectory(os.path.join(out_dir, "trajectory.txt"), sort=False)
    traj = sorted(path, key=lambda p: p[0])
    up = load_updates(os.path.join(out_dir, "updates.tsv"))
    stats_path = os.path.join(out_dir, "stats.json")
    stats = {}
    if os.path.exists(stats_path):
        with open(stats_path) as f:
            stats = json.load(f)
    particles = float(stats.get("particles", 30))
    episodes = _episodes(stats)
    conflicts = _episodes(stats, "map_conflict_intervals")

    fig = plt.figure(figsize=(15, 7.5))
    gs = fig.add_gridspec(4, 2, width_ratios=[1.15, 1.0], hspace=0.35, wspace=0.3)
    ax = fig.add_subplot(gs[:, 0])
    h, w = grid.data.shape
    x0, y0 = grid.origin[0], grid.origin[1]
    ext = (x0, x0 + w * grid.resolution, y0, y0 + h * grid.resolution)
    ax.imshow(mapio.to_png_array(grid), cmap="gray", vmin=0, vmax=255, extent=ext, interpolation="nearest")
    if path:
        xy = np.array([[p[0], p[1]] for _, p in path])
        if len(xy) > 1:
            seg = np.stack([xy[:-1], xy[1:]], axis=1)
            lc = LineCollection(seg, cmap="viridis", linewidths=1.0)
            lc.set_array(np.arange(len(seg), dtype=float))  # a segment's colour: its first scan's index
            lc.set_clim(0, len(xy) - 1)
            ax.add_collection(lc)
            # beside the map, as tall as it (equal aspect)
            cax = make_axes_locatable(ax).append_axes("right", size="3%", pad=0.08)
            cb = fig.colorbar(lc, cax=cax)
            cb.set_label(PATH_COLOUR_LABEL, fontsize=8)
            cb.ax.tick_params(labelsize=7)
        ax.plot(xy[0, 0], xy[0, 1], "o", color="tab:green", ms=6, label="start")
        # keep the view on what was mapped and travelled
        known = np.argwhere(grid.data >= 0)
        if len(known):
            r0, c0 = known.min(axis=0)
            r1, c1 = known.max(axis=0)
            lo = np.minimum(xy.min(axis=0), [x0 + c0 * grid.resolution, y0 + r0 * grid.resolution])
            hi = np.maximum(xy.max(axis=0), [x0 + (c1 + 1) * grid.resolution, y0 + (r1 + 1) * grid.resolution])
            pad = 0.03 * float(max(hi - lo)) + 0.5
            ax.set_xlim(lo[0] - pad, hi[0] + pad)
            ax.set_ylim(lo[1] - pad, hi[1] + pad)
    details = []  # under the log's name
    if relations_path:
        rel = relations.load_relations(relations_path)
        res = relations.evaluate(traj, rel)
        rows, _ = relations.matched_relations(traj, rel)
        bad = [[(p1[0], p1[1]), (p2[0], p2[1])] for p1, p2, et, _ in rows if et > bad_relation]
        if bad:
            ax.add_collection(LineCollection(bad, colors="red", linewidths=0.6, alpha=0.6))
            ax.plot([], [], color="red", label="relations off by > %.2f m (%d)" % (bad_relation, len(bad)))
        if res["n"]:
            details.append("trans %.4f m  rot %.2f deg  (%d relations)" % (
                res["trans"]["mean"], res["rot"]["mean"], res["n"]))
    if stats.get("lost_track"):
        details.append("LOST TRACK (%d episode%s)" % (len(episodes), "" if len(episodes) == 1 else "s"))
    if conflicts:
        details.append("map conflicts: %d" % len(conflicts))
    ax.set_title("\n".join([run_title(out_dir, stats)] + (["   ".join(details)] if details else [])), fontsize=10)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")
    ax.legend(loc="best", fontsize=8)

    scans = up["scan"]
    panels = [  # (label, values, colour, legend, y range)
        ("Neff / N", up["neff"] / particles, "tab:blue", "Neff / N", (0, 1.05)),
        ("score ratio", up["score_ratio"], "tab:green", "best particle", (0, 1.05)),
        ("obstacles in free space", up["conflict_ratio"], "tab:orange", "share of matched obstacles", None),
        ("beams through walls", up["crossing_beams"] / np.maximum(up["beams"], 1), "tab:purple", "share of beams",
         None),
    ]
    last = scans[-1] if len(scans) else max(len(traj), 1)
    for k, (name, values, color, label, ylim) in enumerate(panels):
        a = fig.add_subplot(gs[k, 1])
        a.plot(scans, values, color=color, lw=0.7, label=label)
        extra = []  # legend entries of the shaded spans
        if k == 0 and len(scans):
            rs = scans[up["resampled"] > 0.5]
            a.plot(rs, np.full(len(rs), 1.02), "|", color="k", ms=4, label="resampled")
        if k == 1 and len(scans):  # where the wide search moved particles (a pose the hill climb missed)
            ws = up["wide_search_moved"] > 0
            if ws.any():
                a.plot(scans[ws], values[ws], "v", color="k", ms=5, label="wide search")
        for s0, s1 in episodes:
            a.axvspan(s0, s1 if s1 is not None else last, color="red", alpha=0.2, lw=0)
        if episodes and k == 0:  # the red spans are on every panel: said once, on the first
            extra.append(Patch(facecolor="red", alpha=0.2, label=LOST_TRACK_LABEL))
        if k == len(panels) - 1:  # map-conflict warnings, on the panel they come from
            for s0, s1 in conflicts:
                a.axvspan(s0, s1 if s1 is not None else last, color="tab:orange", alpha=0.35, lw=0)
            if conflicts:
                extra.append(Patch(facecolor="tab:orange", alpha=0.35, label=MAP_CONFLICT_LABEL))
        # a legend where there is more than the panel's one line (its name is the y label)
        handles, _ = a.get_legend_handles_labels()
        if len(handles) > 1 or extra:
            a.legend(handles=handles + extra, loc="lower left", fontsize=7, ncol=2)
        if ylim:
            a.set_ylim(*ylim)
        a.set_ylabel(name, fontsize=8)
        a.tick_params(labelsize=7)
        a.set_xlim(0, max(1, last))
        if k == len(panels) - 1:
            a.set_xlabel("scan index of the log (one point per filter update)", fontsize=8)
    return fig


def plot_run(out_dir, png=None, relations_path=None, bad_relation=0.2):
    """Writes the figure; returns its path. Raises OSError/ValueError on missing or bad files."""
    fig = build_figure(out_dir, relations_path, bad_relation)  # selects the Agg backend first
    import matplotlib.pyplot as plt
    png = png or os.path.join(out_dir, "run.png")
    fig.savefig(png, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return png


def plot_run_or_warn(out_dir, relations_path=None, prog="plot_slam_run"):
    """plot_run for the benches: the figure's path, or None with a warning on stderr (a figure
    must never cost a benchmark its table)."""
    try:
        return plot_run(out_dir, relations_path=relations_path)
    except Exception as e:  # noqa: BLE001 - matplotlib missing, odd files: report and go on
        sys.stderr.write("%s: no figure for %s: %s\n" % (prog, out_dir, e))
        return None


def main(argv=None):
    ap = argparse.ArgumentParser(prog="plot_slam_run", description=__doc__.split("\n\n")[0])
    ap.add_argument("out_dir", help="a slam_offline --out directory")
    ap.add_argument("--relations", help="relations file of the log (Kuemmerle et al. 2009 format)")
    ap.add_argument("--png", help="output picture (default OUT_DIR/run.png)")
    ap.add_argument("--bad-relation", type=float, default=0.2,
                    help="draw relations whose translational error exceeds this [m] (default 0.2)")
    args = ap.parse_args(argv)
    try:
        png = plot_run(args.out_dir, args.png, args.relations, args.bad_relation)
    except (OSError, ValueError, KeyError, mapio.MapFormatError) as e:
        sys.stderr.write("plot_slam_run: %s\n" % e)
        return 2
    print(png)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
