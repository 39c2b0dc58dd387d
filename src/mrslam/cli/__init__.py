"""Command-line tools of mrslam (ROS-free mains behind the two-line scripts in scripts/)."""

import sys

from mrslam.mapio import MapFormatError, load_map


def run_main(run, argv):
    """Call run(argv); exit the process with its status, or return it if argv was given."""
    status = run(sys.argv[1:] if argv is None else argv)
    if argv is None:
        sys.exit(status)
    return status


def load_maps(prog, *paths):
    """The map_server maps at paths, or None after a clear error message on stderr."""
    try:
        return [load_map(p) for p in paths]
    except MapFormatError as e:
        print("%s: error: %s" % (prog, e), file=sys.stderr)
        return None
