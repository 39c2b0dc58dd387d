"""merge_maps: fuse map B into map A's frame and save the global map.

    rosrun mrslam merge_maps A.yaml B.yaml --x X --y Y (--theta RAD | --theta-deg DEG) --out merged.yaml
                             [--resolution R] [--max-cells N] [--mode trinary|raw]

(X, Y, THETA) is the pose of B's map frame in A's map frame (align_maps' output: x, y in metres,
theta in radians). The output is in A's map frame, at R m/cell (default: the finer input).
"""

import argparse
import math
import os
import sys
import time

from mrslam.cli import load_maps, run_main
from mrslam.mapio import map_image_path, save_map, saved_image_path
from mrslam.merge import MAX_CELLS, MergeTooLargeError, merge


def main(argv=None):
    """Run the command; exits the process with its status (returns it if argv is given)."""
    return run_main(_run, argv)


def _run(argv):
    ap = argparse.ArgumentParser(prog="merge_maps", description=__doc__.split("\n\n")[0])
    ap.add_argument("map_a", help="map_server YAML of the reference map (A); the output is in its frame")
    ap.add_argument("map_b", help="map_server YAML of the map to place (B)")
    ap.add_argument("--x", type=float, required=True, metavar="M", help="x of B's map frame in A's map frame [m]")
    ap.add_argument("--y", type=float, required=True, metavar="M", help="y of B's map frame in A's map frame [m]")
    rot = ap.add_mutually_exclusive_group(required=True)
    rot.add_argument("--theta", type=float, metavar="RAD", help="rotation of B's map frame in A's, in radians "
                                                 "(align_maps' theta)")
    rot.add_argument("--theta-deg", type=float, metavar="DEG", help="the same rotation in degrees (instead of --theta)")
    ap.add_argument("--out", required=True, help="output YAML (PGM written beside it)")
    ap.add_argument("--resolution", type=float, default=None, metavar="R", help="[m/cell] (> 0), default: finer input")
    ap.add_argument("--max-cells", type=int, default=MAX_CELLS, metavar="N",
                    help="refuse to write a global map larger than this many cells (default %d)" % MAX_CELLS)
    ap.add_argument("--mode", choices=("trinary", "raw"), default="trinary",
                    help="map_server mode of the output: trinary (map_saver's free/occupied/unknown, default) "
                         "or raw (keeps the fused occupancy 0..100)")
    args = ap.parse_args(argv)
    theta = args.theta if args.theta is not None else math.radians(args.theta_deg)
    if not all(math.isfinite(v) for v in (args.x, args.y, theta)):
        print("merge_maps: error: --x/--y/--theta must be finite", file=sys.stderr)
        return 2
    if args.theta is not None and abs(args.theta) > 2 * math.pi:
        print("merge_maps: warning: --theta %g is in radians (%.1f deg); for degrees use --theta-deg"
              % (args.theta, math.degrees(args.theta)), file=sys.stderr)
    if args.max_cells < 1:
        print("merge_maps: error: --max-cells must be >= 1", file=sys.stderr)
        return 2
    maps = load_maps("merge_maps", args.map_a, args.map_b)
    if maps is None:
        return 2
    a, b = maps
    problem = _output_problem(args.out, ((args.map_a, a), (args.map_b, b)))
    if problem:
        print("merge_maps: error: --out %s: %s" % (args.out, problem), file=sys.stderr)
        return 2
    res = min(a.resolution, b.resolution) if args.resolution is None else args.resolution
    if not (math.isfinite(res) and res > 0):
        print("merge_maps: error: --resolution must be > 0", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    try:
        g = merge([(a, (0.0, 0.0, 0.0)), (b, (args.x, args.y, theta))], res, max_cells=args.max_cells)
    except MergeTooLargeError as e:
        print("merge_maps: error: %s (or raise --max-cells)" % e, file=sys.stderr)
        return 2
    ms = (time.perf_counter() - t0) * 1000
    try:
        save_map(g, args.out, mode=args.mode)
    except OSError as e:
        print("merge_maps: error: cannot write %s: %s" % (args.out, e), file=sys.stderr)
        return 2
    print("merge_maps: %dx%d cells at %.3f m -> %s (%.0f ms)" % (g.width, g.height, res, args.out, ms),
          file=sys.stderr)
    return 0


def _output_problem(out, inputs):
    """Why ``out`` cannot be the merged map's YAML, or None: it must be a YAML name, and
    neither it nor the PGM written beside it may be one of the input maps' files (``inputs``:
    (YAML path, Grid loaded from it))."""
    if os.path.splitext(out)[1].lower() not in (".yaml", ".yml"):
        return "name the output YAML (e.g. merged.yaml); the PGM is written beside it"
    written = {os.path.realpath(out), os.path.realpath(saved_image_path(out))}
    for path, grid in inputs:
        clash = written & {os.path.realpath(path), os.path.realpath(map_image_path(path, grid.meta))}
        if clash:
            return "would overwrite the input map's file %s" % sorted(clash)[0]
    return None


if __name__ == "__main__":
    main()
