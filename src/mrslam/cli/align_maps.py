"""align_maps: pose of map B's frame in map A's frame, as one JSON object.

    rosrun mrslam align_maps A.yaml B.yaml [--detector orb|sift] [--min-acceptance V]

Prints {"ok": bool, "x": m, "y": m, "theta": rad, "inliers": n,
"acceptance": 0..1, "ms": t} on stdout; exit 0 whether or not an alignment
was found, 2 (with a message on stderr) for unreadable input.
"""

import argparse
import json
import sys

from mrslam.align import AlignParams, align
from mrslam.cli import load_maps, run_main


def main(argv=None):
    """Run the command; exits the process with its status (returns it if argv is given)."""
    return run_main(_run, argv)


def _run(argv):
    ap = argparse.ArgumentParser(prog="align_maps", description=__doc__.split("\n\n")[0])
    ap.add_argument("map_a", help="map_server YAML of the reference map (A)")
    ap.add_argument("map_b", help="map_server YAML of the map to place (B)")
    ap.add_argument("--detector", choices=("orb", "sift"), default="orb")
    ap.add_argument("--min-acceptance", type=float, default=AlignParams.min_acceptance, metavar="A",
                    help="lowest acceptance index (0..1) on the overlap for an alignment (default %g)"
                         % AlignParams.min_acceptance)
    ap.add_argument("--verbose", action="store_true", help="also print the reason on stderr")
    args = ap.parse_args(argv)
    if not 0.0 <= args.min_acceptance <= 1.0:      # also refuses nan
        print("align_maps: error: --min-acceptance must be within 0..1 (an acceptance index), got %r"
              % args.min_acceptance, file=sys.stderr)
        return 2
    maps = load_maps("align_maps", args.map_a, args.map_b)
    if maps is None:
        return 2
    a, b = maps
    res = align(a, b, AlignParams(detector=args.detector, min_acceptance=args.min_acceptance))
    if args.verbose or not res.ok:
        print("align_maps: %s" % (res.reason or "ok"), file=sys.stderr)
    print(json.dumps(res.to_json_dict()))
    return 0


if __name__ == "__main__":
    main()
