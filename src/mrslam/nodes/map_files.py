"""map_saver and map_server of the ROS navigation stack, for the machines without them.

Debian packages no map_server, so a team on Debian's ROS could not save the maps it builds nor
serve a saved one. These two nodes do what map_server's two executables do, with the same
command lines, topics and service (``rosrun mrslam map_saver -f office map:=/robot_0/global_map``;
``rosrun mrslam map_server office.yaml``), over :mod:`mrslam.mapio`'s readers and writer.

map_saver: waits for one ``nav_msgs/OccupancyGrid`` on ``map`` (remap it), writes NAME.pgm and
NAME.yaml (map_server's format: free 254, occupied 0, unknown 205; ``--occ`` / ``--free`` are
the cell values in % from which a cell is written occupied / up to which it is written free,
65 and 25 as map_saver's) and exits. A malformed map is logged and the next one awaited; a file
that cannot be written ends it with status 1.

map_server: reads MAP.yaml (what map_server reads: PGM, PNG, ..., modes trinary / scale / raw,
negate, thresholds), or map_server's deprecated ``IMAGE RESOLUTION`` pair (origin 0, trinary,
``~negate`` / ``~occupied_thresh`` / ``~free_thresh`` as private parameters), and serves it
latched on ``map`` and ``map_metadata`` and by the ``static_map`` service
(``nav_msgs/GetMap``), in the frame ``~frame_id`` (default ``map``). An unreadable map ends it
at once with a one-line message and status 1.
"""

import argparse
import os
import queue
import sys
import time

import rospy
from nav_msgs.msg import MapMetaData
from nav_msgs.srv import GetMap, GetMapResponse
from rospy.numpy_msg import numpy_msg

from mrslam import mapio
from mrslam.nodes.rosconv import OccupancyGridNp, grid_from_msg, grid_to_msg

GetMapResponseNp = numpy_msg(GetMapResponse)
# map_server's private parameters of its deprecated IMAGE RESOLUTION form, with its defaults
LEGACY_DEFAULTS = {"negate": 0, "occupied_thresh": mapio.OCCUPIED_THRESH, "free_thresh": mapio.FREE_THRESH}


def _saver_args(argv):
    ap = argparse.ArgumentParser(
        prog="map_saver",
        description="Save the next nav_msgs/OccupancyGrid on the topic `map` (remap it: "
                    "map:=/robot_0/global_map) as map_server's NAME.pgm + NAME.yaml, then exit.")
    ap.add_argument("-f", dest="name", default="map",
                    help="output path without extension (default: map, i.e. ./map.pgm and ./map.yaml)")
    ap.add_argument("--occ", type=int, default=65,
                    help="cells of this value (%%) or more are written occupied (default 65)")
    ap.add_argument("--free", type=int, default=25,
                    help="cells from 0 up to this value (%%) are written free (default 25)")
    ap.add_argument("--mode", choices=("trinary", "raw"), default="trinary",
                    help="trinary: map_saver's free/occupied/unknown (default); raw: every cell "
                         "value kept (YAML mode: raw)")
    ap.add_argument("--timeout", type=float, default=0.0,
                    help="give up with status 1 after this many seconds of wall time without a "
                         "map (default 0: wait as long as it takes)")
    a = ap.parse_args(argv)
    if not 0 <= a.free < a.occ <= 100:
        ap.error("need 0 <= --free (%d) < --occ (%d) <= 100" % (a.free, a.occ))
    if a.timeout < 0:
        ap.error("--timeout must be >= 0, got %g" % a.timeout)
    return a


class MapSaver:
    """Takes the maps the subscriber receives (:meth:`on_map`, on rospy's threads) and saves the
    first well-formed one in the caller's thread (:meth:`run`), so that a timeout or a
    shutdown never meets a half-written file and two publishers never write it at once."""

    def __init__(self, args, topic):
        self.args, self.topic = args, topic
        self.inbox = queue.Queue(maxsize=1)

    def on_map(self, msg):
        while True:                 # the newest map waits; an older one not yet looked at goes
            try:
                self.inbox.put_nowait(msg)
                return
            except queue.Full:
                try:
                    self.inbox.get_nowait()
                except queue.Empty:
                    pass

    def check(self, msg):
        """The grid of a well-formed map, or None (logged)."""
        try:
            grid = grid_from_msg(msg)     # also refuses a map with no cells
        except ValueError as e:
            rospy.logerr("map_saver: ignoring a malformed map on %s: %s; waiting for the next",
                         self.topic, e)
            return None
        return grid

    def save(self, grid):
        """Writes the files; the exit status (0 written, 1 not writable)."""
        rospy.loginfo("map_saver: received a %d X %d map @ %.3f m/pix", grid.width, grid.height,
                      grid.resolution)
        yaml_path = os.path.abspath(self.args.name + ".yaml")
        try:
            pgm = mapio.save_map(grid, yaml_path, mode=self.args.mode, free_max=self.args.free,
                                 occupied_min=self.args.occ)
        except OSError as e:
            rospy.logerr("map_saver: cannot write %s: %s", yaml_path, e)
            return 1
        rospy.loginfo("map_saver: wrote %s and %s", pgm, yaml_path)
        return 0

    def run(self, timeout):
        """Waits for a well-formed map and saves it; the exit status (1 also when `timeout` s of
        wall time pass first: the saver must give up when a sim clock stands still too)."""
        t0 = time.monotonic()
        while not rospy.is_shutdown():
            if timeout and time.monotonic() - t0 > timeout:
                rospy.logerr("map_saver: no map on %s within %g s", self.topic, timeout)
                return 1
            try:
                msg = self.inbox.get(timeout=0.05)
            except queue.Empty:
                continue
            grid = self.check(msg)
            if grid is not None:
                return self.save(grid)
        return 1


def saver_main(argv=None):
    argv = rospy.myargv(sys.argv if argv is None else argv)[1:]
    args = _saver_args(argv)
    rospy.init_node("map_saver", anonymous=True)
    saver = MapSaver(args, rospy.resolve_name("map"))
    sub = rospy.Subscriber("map", OccupancyGridNp, saver.on_map, queue_size=1, buff_size=2 ** 26)
    rospy.loginfo("map_saver: waiting for the map on %s", sub.resolved_name)
    status = saver.run(args.timeout)
    sub.unregister()
    sys.exit(status)


def _server_args(argv):
    ap = argparse.ArgumentParser(
        prog="map_server",
        description="Serve a map_server map file (YAML + image) on `map` and `map_metadata` "
                    "(latched) and by the `static_map` service (nav_msgs/GetMap).")
    ap.add_argument("map", help="the map's YAML file (or, with RESOLUTION, its image)")
    ap.add_argument("resolution", nargs="?", metavar="RESOLUTION",
                    help="map_server's deprecated form: MAP is an image at RESOLUTION m/cell, "
                         "origin (0, 0, 0), trinary; _negate:=, _occupied_thresh:=, "
                         "_free_thresh:= (0, 0.65, 0.196) as in map_server")
    return ap.parse_args(argv)


def server_main(argv=None):
    argv = rospy.myargv(sys.argv if argv is None else argv)[1:]
    args = _server_args(argv)
    # read before talking to the master: a bad file fails at once, master or not
    try:
        if args.resolution is None:
            grid = mapio.load_map(args.map)
        else:
            grid = mapio.load_image_map(args.map, args.resolution)
    except mapio.MapFormatError as e:
        sys.stderr.write("map_server: %s\n" % e)
        sys.exit(1)
    rospy.init_node("map_server")
    if args.resolution is not None:
        rospy.logwarn("map_server: the IMAGE RESOLUTION form is deprecated (as in map_server); "
                      "save a YAML with the map (rosrun mrslam map_saver) and serve that")
        # that form takes negate and the thresholds as private parameters, as map_server's does
        given = {k: rospy.get_param("~" + k, d) for k, d in LEGACY_DEFAULTS.items()}
        if given != LEGACY_DEFAULTS:
            try:
                grid = mapio.load_image_map(args.map, args.resolution, **given)
            except mapio.MapFormatError as e:
                rospy.logfatal("map_server: %s", e)
                sys.exit(1)
    frame_id = rospy.get_param("~frame_id", "map")
    msg = grid_to_msg(grid, frame_id, rospy.Time.now())
    meta_pub = rospy.Publisher("map_metadata", MapMetaData, queue_size=1, latch=True)
    meta_pub.publish(msg.info)
    map_pub = rospy.Publisher("map", OccupancyGridNp, queue_size=1, latch=True)
    map_pub.publish(msg)
    response = GetMapResponseNp(map=msg)  # numpy serialisation: big maps go out as one buffer

    def serve(_req):
        return response

    rospy.Service("static_map", GetMap, serve)
    rospy.loginfo("map_server: serving %s, a %d X %d map @ %.3f m/cell in frame %s",
                  os.path.abspath(args.map), grid.width, grid.height, grid.resolution, frame_id)
    rospy.spin()
