"""merge_maps: fuse map B into map A's frame and save the global map.

    rosrun mrslam merge_maps A.yaml B.yaml --x X --y Y --theta T --out merged.yaml [--resolution R]

(X, Y, T) is the pose of B's map frame in A's map frame (align_maps' output).
The output is in A's map frame, at R m/cell (default: the finer input).
"""

import argparse
import math
import sys
import time

from mrslam.cli import load_maps, run_main
from mrslam.mapio import save_map
from mrslam.merge import merge


def main(argv=None):
    """Run the command; exits the process with its status (returns it if argv is given)."""
    return run_main(_run, argv)


def _run(argv):
    ap = argparse.ArgumentParser(prog="merge_maps", description=__doc__.split("\n\n")[0])
    ap.add_argument("map_a")
    ap.add_argument("map_b")
    ap.add_argument("--x", type=float, required=True, help="[m]")
    ap.add_argument("--y", type=float, required=True, help="[m]")
    ap.add_argument("--theta", type=float, required=True, help="[rad]")
    ap.add_argument("--out", required=True, help="output YAML (PGM written beside it)")
    ap.add_argument("--resolution", type=float, default=0.0, help="[m/cell], default: finer input")
    args = ap.parse_args(argv)
    if not all(math.isfinite(v) for v in (args.x, args.y, args.theta)):
        print("merge_maps: error: --x/--y/--theta must be finite", file=sys.stderr)
        return 2
    maps = load_maps("merge_maps", args.map_a, args.map_b)
    if maps is None:
        return 2
    a, b = maps
    res = args.resolution or min(a.resolution, b.resolution)
    if res <= 0:
        print("merge_maps: error: --resolution must be > 0", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    g = merge([(a, (0.0, 0.0, 0.0)), (b, (args.x, args.y, args.theta))], res)
    ms = (time.perf_counter() - t0) * 1000
    try:
        save_map(g, args.out)
    except OSError as e:
        print("merge_maps: error: cannot write %s: %s" % (args.out, e), file=sys.stderr)
        return 2
    print("merge_maps: %dx%d cells at %.3f m -> %s (%.0f ms)" % (g.width, g.height, res, args.out, ms),
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    main()
