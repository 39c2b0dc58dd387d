"""bag_player: `rosbag play` with bag paths relative to the directory roslaunch was started in.

roslaunch runs its nodes in $ROS_HOME (~/.ros), so `rosbag play out.bag` started from a launch
file looks for ~/.ros/out.bag. launch/team_bag.launch runs this wrapper instead:

    bag_player --dir DIR --bags "A.bag B.bag" [--dry-run] [rosbag play options and ROS remappings]

Each of --bags (space-separated; ~ expanded) that is not absolute is taken relative to DIR (the
launch file passes $(optenv PWD), the shell's directory; a relative DIR is itself taken against
$PWD, not against $ROS_HOME). Without --dir (run by hand: rosrun mrslam bag_player ...), relative
bags are taken against $PWD (the shell's directory), else the current directory. Every bag must be an existing, readable
file, or the wrapper exits with status 2 naming the missing file and the directory it looked in.
Then it execs rosbag's player (the executable of `rosrun rosbag play`) with the other arguments
unchanged, followed by the absolute bag paths, so the node keeps its name, `required` and exit
status. --dry-run prints that command instead of running it.
"""

import argparse
import os
import shlex
import sys


def resolve(bags, directory):
    """(absolute paths, errors) of the bags, relative ones taken against directory."""
    paths, errors = [], []
    for bag in bags:
        path = os.path.expanduser(bag)
        if not os.path.isabs(path):
            if not directory:
                errors.append("bag %s is a relative path but the launching directory is unknown (--dir is "
                              "empty: $PWD was not set where roslaunch started; pass bag_dir:=DIR or "
                              "absolute bag paths)" % bag)
                continue
            path = os.path.join(directory, path)
        path = os.path.normpath(path)
        if not os.path.isfile(path):
            errors.append("no bag %s: %s does not exist (looked in %s)"
                          % (bag, path, directory if not os.path.isabs(os.path.expanduser(bag))
                             else os.path.dirname(path)))
        elif not os.access(path, os.R_OK):
            errors.append("bag %s is not readable" % path)
        paths.append(path)
    return paths, errors


def player_executable():
    try:
        import roslib.packages
        found = roslib.packages.find_node("rosbag", "play")
    except Exception as e:  # noqa: BLE001 - any failure of the lookup is reported the same way
        sys.exit("bag_player: cannot find rosbag's player: %s" % e)
    if not found:
        sys.exit("bag_player: cannot find rosbag's player (rosrun rosbag play); is ros-rosbag installed?")
    return found[0]


def main(argv=None):
    ap = argparse.ArgumentParser(prog="bag_player", description=__doc__.split("\n\n")[0],
                                 epilog="Other arguments are passed on to rosbag play.", allow_abbrev=False)
    ap.add_argument("--dir", default=None, help="directory relative bag paths are resolved against "
                    "(default: $PWD, else the current directory)")
    ap.add_argument("--bags", required=True, help="space-separated bag files")
    ap.add_argument("--dry-run", action="store_true", help="print the rosbag play command, do not run it")
    args, rest = ap.parse_known_args(sys.argv[1:] if argv is None else argv)
    bags = args.bags.split()
    if not bags:
        sys.exit("bag_player: no bags given (--bags is empty)")
    if args.dir is None:    # by hand: the shell's directory ($PWD; under roslaunch the cwd is $ROS_HOME)
        args.dir = os.environ.get("PWD") or os.getcwd()
    directory = os.path.expanduser(args.dir) if args.dir else ""
    if directory and not os.path.isabs(directory):
        # the node runs in $ROS_HOME: a relative --dir means the launching shell's directory
        pwd = os.environ.get("PWD", "")
        if not pwd:
            sys.exit("bag_player: --dir %s is relative and $PWD is not set; pass an absolute directory" % args.dir)
        directory = os.path.join(pwd, directory)
    directory = os.path.normpath(directory) if directory else ""
    paths, errors = resolve(bags, directory)
    if errors:
        for e in errors:
            print("bag_player: %s" % e, file=sys.stderr)
        sys.exit(2)
    player = player_executable()
    cmd = [player] + rest + paths
    if args.dry_run:
        print(" ".join(shlex.quote(c) for c in cmd))
        return 0
    sys.stdout.flush()
    os.execv(player, cmd)


if __name__ == "__main__":
    sys.exit(main())
