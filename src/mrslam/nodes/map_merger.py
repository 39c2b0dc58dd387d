"""merger node: align teammates' maps to the own map and fuse them (seed 3.5, 3.7).

Subscribes the own ``map`` and, for every teammate j discovered in ``team``,
``<j>/maps`` (mrslam/MapContributions, as map_exchange received them: j's own
partial map, and the partial maps of other robots that j relays, each with j's
placement of it). Each new partial map of j is aligned
to the own partial map (:func:`mrslam.align.align`) on a worker thread; the
result goes through j's :class:`mrslam.align.TransformHistory`, and the
accepted transform places j's map in the global map. A robot k this robot
never aligned is placed through a teammate j that relays it (this robot's
placement of j composed with j's of k; :class:`mrslam.relay.TeamMaps`). Only
partial maps are aligned and merged, each robot's once: no map that holds the
own walls is ever aligned, and no cells are merged twice. A teammate that
restarts begins a new map frame (a newer epoch): its transform history starts
again, and nothing placed in its old frame is used any more. When the own SLAM
map begins anew (its node restarted: a new ``info.map_load_time``, see
:class:`mrslam.relay.MapStart`), every placement made in the old own frame is
dropped (alignments, known start poses, the relays through them, the own body
trail) and the teammates' maps are aligned to the new map.

Publishes ``global_map`` (latched, frame ``~global_frame``), ``contributions``
(latched, mrslam/MapContributions: every placed robot's newest partial map with
its placement in the own map frame, which map_exchange relays to teammates),
``~alignments`` (std_msgs/String, JSON per teammate: ``accepted``, the placement
used, ``how``, what it rests on (``known``, ``aligned``, ``reciprocal``, ``relay``
or null), ``via``, the teammate it comes through or null, ``aligned``, this robot's
own accepted alignment, ``reciprocal``, the teammate's checked placement of this
robot, inverted, with ``reciprocal_check``, and the evidence) and static tf ``global_frame ->
map_frame`` (identity) and ``global_frame -> <k's map frame>`` for every placed
robot k (frame names from ``mate_frame_format``, default ``{self}/{mate}/map``
so that robots sharing one tf tree never give a frame two parents). A frame
placed before and not any more (its placement was made in an ended map frame)
hangs from ``~unplaced_frame`` (default ``<prefix>/unplaced``, joined to nothing):
tf listeners never forget a static transform, so this is how they stop using
the old placement. It also
serves ``align_maps`` (mrslam/AlignMaps) for live use.

A teammate j that placed this robot's map itself says where (map_exchange puts it on
``<j>/maps`` as an entry with an empty map). While this robot has no accepted alignment of
j's map, the inverse of j's placement is checked on this robot's own two maps
(:func:`mrslam.align.check_placement`: acceptance, wall match, discounted evidence, overlap, matched walls,
conflicts, degeneracy) and, if it passes, places j (``how`` ``reciprocal``): a pair of
robots whose alignments succeed one way only are merged both ways. It is checked again
whenever j's map, the own map or j's placement changes, dropped when a check fails or
either robot begins a new map frame, and kept while j no longer sends one (it holds for
the two map frames it was made in); the own accepted alignment, once there is one, takes
precedence.

``~known_start_poses`` (optional, ``{prefix: {x: m, y: m, theta_deg: deg}}``,
this robot's among them): start poses in one common frame, known beforehand
(robots deployed from known places, or a test that isolates the
mutual-detection filter from alignment). A SLAM map frame is the robot's
start pose, so the teammates listed are merged and their frames published
with the transform between the two start poses from the start; they are not
aligned.

Footprint clearing (``~clear_bodies``, default true): the merger keeps the
trajectory of every robot's body (its own ``pose`` and the teammates'
``<j>/pose`` as map_exchange publishes them, each in that robot's map frame,
one point per ``~body_step`` m) and marks free, in the rendered global map,
every cell within the robot-table radius of a place a body has been (through
the robot's placement for a teammate): where a robot's body has been there
is no static obstacle. This removes the teammate footprints the filter
cannot prevent, those laid down before a transform existed (costmap_2d's
footprint clearing, applied to the merged map).

``~max_global_cells`` (default :data:`mrslam.merge.MAX_CELLS`, 50 M cells):
a global map that would be larger (a transform far off, or a too fine
``~resolution``) is not rendered: the merger logs an error naming its size
and every contribution's placement, and ``global_map`` keeps the last one
published.
"""

import json
import math
import queue
import threading
import time

import rospy
import tf2_ros
from geometry_msgs.msg import PoseStamped
from std_msgs.msg import String

from mrslam import align as malign
from mrslam import merge as mmerge
from mrslam import exchange
from mrslam.exchange import map_crc
from mrslam.geometry import between, inverse
from mrslam.msg import Team
from mrslam.nodes.rosconv import (contributions_from_msg, contributions_to_msg, grid_from_msg,
                                  grid_to_msg, MapContributionsNp, OccupancyGridNp,
                                  robot_table_from_params, transform_msg)
from mrslam.nodes.shutdown import quiet_at_shutdown
from mrslam.relay import MapStart, TeamMaps
from mrslam.srv import AlignMaps, AlignMapsResponse


def align_params_from_ros(ns="~align/"):
    p = malign.AlignParams()
    for k in vars(p):
        full = ns + k
        if rospy.has_param(full):
            setattr(p, k, type(getattr(p, k))(rospy.get_param(full)))
    return p


def known_transforms_from_ros(me, name="~known_start_poses"):
    """{mate: pose of mate's map frame in mine} from ``{prefix: {x, y, theta_deg}}`` start poses.

    Bad entries are logged and skipped; without the own prefix in the list nothing is known.
    """
    raw = rospy.get_param(name, {}) or {}
    if not isinstance(raw, dict):
        rospy.logerr("merger: %s must be a mapping {prefix: {x, y, theta_deg}}, got %r", name, raw)
        return {}
    starts = {}
    for prefix, v in raw.items():
        try:
            pose = (float(v["x"]), float(v["y"]), math.radians(float(v["theta_deg"])))
            if not all(math.isfinite(c) for c in pose):
                raise ValueError("not finite")
        except (KeyError, TypeError, ValueError) as e:
            rospy.logerr("merger: %s/%s: expected {x, y, theta_deg} numbers, got %r (%s)", name, prefix, v, e)
            continue
        starts[str(prefix)] = pose
    if starts and me not in starts:
        rospy.logerr("merger: %s lists no start pose of this robot (%s); ignored", name, me)
        return {}
    return {p: between(starts[me], pose) for p, pose in starts.items() if p != me}


def history_params_from_ros(ns="~history/"):
    p = malign.HistoryParams()
    for k in vars(p):
        full = ns + k
        if rospy.has_param(full):
            v = rospy.get_param(full)
            setattr(p, k, math.radians(v) if k == "rotation_tolerance" else type(getattr(p, k))(v))
    return p


class MapMergerNode:
    def __init__(self):
        entries, self.me = robot_table_from_params("merger")
        self.known = {e.prefix for e in entries}
        self.map_frame = rospy.get_param("~map_frame", self.me.prefix + "/map")
        self.global_frame = rospy.get_param("~global_frame", self.me.prefix + "/Global_map")
        # a teammate frame no longer placed hangs from this one, joined to nothing (see _publish_tf)
        self.unplaced_frame = rospy.get_param("~unplaced_frame", self.me.prefix + "/unplaced")
        self.mate_frame_format = rospy.get_param("mate_frame_format", "{self}/{mate}/map")
        taken = {self.global_frame, self.map_frame} | {self.mate_frame(p) for p in self.known}
        if not self.unplaced_frame or self.unplaced_frame in taken:
            default = self.me.prefix + "/unplaced"
            rospy.logerr("merger: ~unplaced_frame %r must be a frame of its own (not the global, "
                         "own or a teammate's map frame); using %s", self.unplaced_frame, default)
            self.unplaced_frame = default
        self.resolution = float(rospy.get_param("~resolution", 0.05))
        self.merge_period = 1.0 / float(rospy.get_param("~merge_rate", 0.5))
        self.align_params = align_params_from_ros()
        self.history_params = history_params_from_ros()
        raw = rospy.get_param("~max_global_cells", mmerge.MAX_CELLS)
        try:
            self.max_global_cells = int(float(raw))   # YAML reads 5e7 as a string
        except (TypeError, ValueError):
            self.max_global_cells = 0
        if self.max_global_cells < 1:
            rospy.logerr("merger: ~max_global_cells must be a number >= 1, got %r; using %d",
                         raw, mmerge.MAX_CELLS)
            self.max_global_cells = mmerge.MAX_CELLS
        self.global_map = mmerge.GlobalMap(self.resolution, frame_id=self.global_frame,
                                           max_cells=self.max_global_cells)
        self._render_error_logged = None   # monotonic time the last render error was logged
        self.histories = {}
        self.known_tf = {m: t for m, t in known_transforms_from_ros(self.me.prefix).items()
                         if m in self.known}
        self.radius = {e.prefix: e.radius for e in entries}
        self.clear_bodies = bool(rospy.get_param("~clear_bodies", True))
        self.body_step = float(rospy.get_param("~body_step", 0.05))
        self.bodies = {}          # robot -> [(x, y)] places its body has been, in its map frame
        self.pose_subs = {}
        self.team = TeamMaps(self.me.prefix, self.known_tf)   # every robot's map and placement
        self.last_result = {}     # mate -> AlignResult
        self.reciprocal_offer = {}  # mate -> (its placement of my map inverted, its epoch)
        self.reciprocal_result = {}  # mate -> AlignResult of the last check of that offer
        self._checked = {}        # mate -> (offer, own grid, its grid) of the last check
        self.subs = {}
        self.own = None
        self.map_start = MapStart()   # tells when the own SLAM map began anew
        self._own_run = 0         # own map frames seen (an alignment of an ended one is dropped)
        self._dirty = False
        self._placed = {}         # robot -> (pose, via) of the maps in the global map
        self._how = {}            # robot -> (via, how placed) as last logged
        self._tf_placements = {}  # robot -> placement or None, as last published on tf
        self._tf_placed = set()   # robots whose frames were ever published under global_frame
        self._tf_unplaced = set()  # of those, the ones hung from unplaced_frame now
        self._contrib_key = None  # what the last published contributions held
        self._contrib_dirty = False
        self._job_key = {}        # mate -> (its map's stamp, epoch, crc, id of the own map) last queued
        self._lock = threading.Lock()
        self._jobs = queue.Queue(maxsize=8)
        self._pending = {}        # (job, mate) -> jobs queued and not yet taken by the worker
        self.tf_static = tf2_ros.StaticTransformBroadcaster()
        self.pub = rospy.Publisher("global_map", OccupancyGridNp, queue_size=1, latch=True)
        self.contrib_pub = rospy.Publisher("contributions", MapContributionsNp, queue_size=1, latch=True)
        self.diag_pub = rospy.Publisher("~alignments", String, queue_size=1, latch=True)
        rospy.Subscriber("map", OccupancyGridNp, self._on_own_map, queue_size=1)
        rospy.Subscriber("team", Team, self._on_team, queue_size=5)
        if self.clear_bodies:
            rospy.Subscriber("pose", PoseStamped, self._on_pose, callback_args=self.me.prefix, queue_size=5)
        rospy.Service("align_maps", AlignMaps, self._on_align_service)
        threading.Thread(target=self._worker, daemon=True, name="merger-align").start()
        rospy.Timer(rospy.Duration(self.merge_period), self._on_timer)
        with self._lock:      # (a map may already have placed someone: publish the latest set)
            self._tf_placements = self._placements()
            self._publish_tf()
        if self.known_tf:
            self._publish_diag()
            rospy.loginfo("merger: known transforms (not aligned): %s", ", ".join(
                "%s (%.3f, %.3f, %.2f deg)" % (m, t[0], t[1], math.degrees(t[2]))
                for m, t in sorted(self.known_tf.items())))
        rospy.loginfo("merger: %s -> %s at %.3f m/cell; teammate frames %s", self.map_frame,
                      self.global_frame, self.resolution, self.mate_frame_format)

    def mate_frame(self, mate):
        return self.mate_frame_format.format(self=self.me.prefix, mate=mate)

    @quiet_at_shutdown
    def _on_team(self, msg):
        for rs in msg.robots:
            p = rs.prefix
            if p == self.me.prefix or p not in self.known:
                continue
            if rs.discovered and p not in self.subs:
                rospy.loginfo("merger: subscribing to MAP topic %s", rospy.resolve_name("%s/maps" % p))
                self.subs[p] = [rospy.Subscriber("%s/maps" % p, MapContributionsNp, self._on_mate_maps,
                                                 callback_args=p, queue_size=1)]
                if self.clear_bodies and p not in self.pose_subs:
                    self.pose_subs[p] = rospy.Subscriber("%s/pose" % p, PoseStamped, self._on_pose,
                                                         callback_args=p, queue_size=5)
            elif not rs.discovered and p in self.subs:
                # the teammate left: stop listening, keep what it contributed
                for sub in self.subs.pop(p):
                    sub.unregister()

    def _on_pose(self, msg, robot):
        x, y = msg.pose.position.x, msg.pose.position.y
        if not (math.isfinite(x) and math.isfinite(y)):
            return
        with self._lock:
            pts = self.bodies.setdefault(robot, [])
            if not pts or math.hypot(x - pts[-1][0], y - pts[-1][1]) >= self.body_step:
                if len(pts) < 200000:
                    pts.append((x, y))
                    self._dirty = True

    def _body_centres(self):
        """{radius: [(x, y)] in the global frame} of every body place whose frame is placed."""
        out = {}
        for robot, pts in self.bodies.items():
            if robot == self.me.prefix:
                pose = (0.0, 0.0, 0.0)
            else:
                place = self.team.placement(robot)
                pose = place[0] if place is not None else None
            if pose is None or not pts or robot not in self.radius:
                continue
            c, s = math.cos(pose[2]), math.sin(pose[2])
            out.setdefault(self.radius[robot], []).extend(
                (pose[0] + c * x - s * y, pose[1] + s * x + c * y) for x, y in pts)
        return out

    @quiet_at_shutdown
    def _on_own_map(self, msg):
        try:
            grid = grid_from_msg(msg)
        except ValueError as e:
            rospy.logerr_throttle(10.0, "merger: bad own map: %s" % e)
            return
        with self._lock:
            renewed = self.map_start.update(msg.info.map_load_time.to_nsec(), msg.header.stamp.to_nsec())
            self.own = grid
            self.global_map.set(self.me.prefix, grid)
            self._dirty = True
            if renewed:
                mates = self._own_map_began_anew()
        if renewed:
            for mate in mates:
                self._queue_alignment(mate)

    def _queue_alignment(self, mate, job="align"):
        """Queue an alignment of mate's map (it also checks mate's placement of mine) or only that
        check. A check is not queued while a job for mate waits (the worker takes the newest maps
        and offer when it runs it, and an alignment does the check too); alignments are queued
        as they come (each is a candidate for mate's transform history)."""
        key = (job, mate)
        with self._lock:
            if job == "check" and (self._pending.get(key) or self._pending.get(("align", mate))):
                return
            self._pending[key] = self._pending.get(key, 0) + 1
        try:
            self._jobs.put_nowait(key)
        except queue.Full:
            with self._lock:
                self._pending[key] = max(0, self._pending.get(key, 0) - 1)
            rospy.logwarn("merger: alignment queue full, skipping %s [%s]", "a map from" if job == "align"
                          else "the check of the placement of my map by", mate)

    def _own_map_began_anew(self):
        """The own SLAM map began anew (its node restarted): every placement made in the old map
        frame goes; the teammates' maps are kept and aligned again. Returns the teammates to
        align (caller holds the lock)."""
        self._own_run += 1
        rospy.logwarn("merger: my SLAM map began anew (map_load_time %.3f): a new map frame; every "
                      "alignment, start pose and body trail of the old one is dropped, the teammates' "
                      "maps are aligned again", self.map_start.began * 1e-9)
        self.team.restart_own()
        self.known_tf.clear()
        self.histories.clear()
        self.last_result.clear()
        self.reciprocal_offer.clear()
        self.reciprocal_result.clear()
        self._checked.clear()
        self._job_key.clear()
        self.bodies.pop(self.me.prefix, None)
        self._refresh()
        self._contrib_dirty = True
        return sorted(self.team.direct)

    @quiet_at_shutdown
    def _on_mate_maps(self, msg, mate):
        """What teammate `mate` sent: its own partial map first, then the maps it relays."""
        try:
            contribs = contributions_from_msg(msg, placements=True)
        except ValueError as e:
            rospy.logerr("merger: ignoring the maps of [%s]: %s", mate, e)
            return
        offers = [c for c in contribs if c.grid is None]
        contribs = [c for c in contribs if c.grid is not None]
        sane = []
        for c in contribs:
            if c.grid.width * c.grid.height > exchange.MAX_CELLS:   # no packet could carry it
                rospy.logerr("merger: ignoring an absurd %dx%d map of [%s] from [%s]", c.grid.width,
                             c.grid.height, c.robot, mate)
            else:
                sane.append(c)
        own = [c for c in sane if c.robot == mate]
        relays = [c for c in sane if c.robot != mate]
        unknown = sorted({c.robot for c in relays} - self.known)
        if unknown:
            rospy.logwarn_throttle(30.0, "merger: [%s] relays maps of %s, not in my robot table; ignored"
                                   % (mate, ", ".join(unknown)))
        relays = [c for c in relays if c.robot in self.known]
        due = False
        with self._lock:
            restarted = set()
            if own:
                c = own[0]
                # align again whenever the teammate's map or the own map changed since the last
                # alignment job (a parked teammate's map stays the same while the own one grows)
                key = (c.stamp, c.epoch, map_crc(c.grid), id(self.own))
                due = key != self._job_key.get(mate)
                self._job_key[mate] = key
                restarted |= self.team.set_direct(mate, c.grid, c.stamp, c.epoch)
            restarted |= self.team.set_relays(mate, relays)
            for robot in restarted:
                rospy.loginfo("merger: [%s] began a new map frame: its alignment starts again", robot)
                self.histories.pop(robot, None)
                self.last_result.pop(robot, None)
                self.reciprocal_offer.pop(robot, None)
                self.reciprocal_result.pop(robot, None)
                self.bodies.pop(robot, None)     # its trail was in its old map frame
            check = self._take_offer(mate, offers, own[0] if own else None)
            self._refresh()
            if mate in self.known_tf or not (due or check):   # given, not aligned; or nothing new
                return
        self._queue_alignment(mate, "align" if due else "check")

    def _take_offer(self, mate, offers, own):
        """Note teammate `mate`'s placement of my map frame, if `offers` (the entries of its maps
        message without a map) hold one; `own` is the message's own map of mate (its frame is
        the placement's). True if the offer is new and wants a check (not while my own accepted
        alignment places mate). A message without one changes nothing: an offer holds for the
        two map frames it was made in (a restart of either drops it), whether or not mate still
        sends it (its merger restarted alone forgets its alignments, not its map frame), and it
        is checked again on every new map. Caller holds the lock."""
        mine = [c for c in offers if c.robot == self.me.prefix and c.origin == mate]
        if len(mine) != len(offers):
            rospy.logwarn_throttle(30.0, "merger: [%s] sent placements without maps of %s; only its "
                                   "own placement of my map is used" % (mate, ", ".join(
                                       sorted("[%s] by [%s]" % (c.robot, c.origin) for c in offers))))
        if not mine or own is None or own.epoch != self.team.epoch.get(mate, 0.0):
            return False       # none, or the frame it is in is not mate's newest here
        c = mine[0]
        if self.map_start.keeps and self.map_start.began and c.stamp * 1e9 < self.map_start.began - 1e6:
            rospy.loginfo_throttle(30.0, "merger: [%s]'s placement of my map was made on a map older than "
                                   "my current one (stamp %.3f before it began at %.3f); not used"
                                   % (mate, c.stamp, self.map_start.began * 1e-9))
            return False
        offer = (inverse(c.pose), own.epoch)
        if self.reciprocal_offer.get(mate) == offer:
            return False
        self.reciprocal_offer[mate] = offer
        hist = self.histories.get(mate)
        return hist is None or hist.accepted is None     # (my own alignment places it otherwise)

    def _check_offer(self, mate):
        """Check teammate `mate`'s placement of my map (inverted) on my own maps; it places mate
        while it passes and mate has no accepted alignment of mine. The same offer on the same
        two maps is checked once."""
        with self._lock:
            hist = self.histories.get(mate)
            if hist is not None and hist.accepted is not None:
                return      # my own alignment places it
            own, got, offer = self.own, self.team.direct.get(mate), self.reciprocal_offer.get(mate)
            run = self._own_run
            last = self._checked.get(mate)
        if own is None or got is None or offer is None or offer[1] != got[2]:
            return
        if last is not None and last[0] == offer and last[1] is own and last[2] is got[0]:
            return          # (a maps message and an alignment job after it: checked already)
        try:
            res = malign.check_placement(own, got[0], offer[0], self.align_params)
        except Exception as e:  # bad input must never kill the node
            rospy.logerr("merger: checking [%s]'s placement of my map failed: %s", mate, e)
            return
        with self._lock:
            if (run != self._own_run or got[2] != self.team.epoch.get(mate, 0.0)
                    or self.reciprocal_offer.get(mate) != offer):
                return      # a restart or a newer offer came meanwhile
            self._checked[mate] = (offer, own, got[0])
            if res.ok:      # (logged before the placement it justifies)
                rospy.loginfo("merger: [%s]'s placement of my map, inverted: x %.3f y %.3f theta %.2f "
                              "deg, checked on my maps (acceptance %.3f, wall match %.3f, overlap %.1f "
                              "m^2, %.0f ms)", mate, res.x, res.y, math.degrees(res.theta),
                              res.acceptance, res.wall_match, res.overlap_m2, res.ms)
            else:
                rospy.loginfo("merger: not using [%s]'s placement of my map: on my maps %s", mate,
                              res.reason)
            before = self.team.reciprocal.get(mate)
            self.team.set_reciprocal(mate, offer[0] if res.ok else None, got[2])
            self.reciprocal_result[mate] = res
            if self.team.reciprocal.get(mate) != before:
                self._refresh()
        self._publish_diag()

    @quiet_at_shutdown
    def _worker(self):
        while not rospy.is_shutdown():
            try:
                job, mate = self._jobs.get(timeout=0.5)
            except queue.Empty:
                continue
            with self._lock:
                self._pending[(job, mate)] = max(0, self._pending.get((job, mate), 0) - 1)
            if job == "align":
                self._align(mate)
            # (after an alignment too: the maps changed, a placement offered is checked again)
            self._check_offer(mate)

    def _align(self, mate):
        """Align mate's newest map to the own map; the result goes through mate's history."""
        with self._lock:
            own, (theirs, _, epoch) = self.own, self.team.direct.get(mate, (None, 0.0, 0.0))
            run = self._own_run
        if own is None or theirs is None:
            return
        try:
            res = malign.align(own, theirs, self.align_params)
        except Exception as e:  # bad input must never kill the node
            rospy.logerr("merger: aligning [%s]'s map failed: %s", mate, e)
            return
        if res.ok and not all(math.isfinite(v) for v in (res.x, res.y, res.theta)):
            rospy.logerr("merger: aligning [%s]'s map gave a non-finite transform (%r, %r, %r); ignored",
                         mate, res.x, res.y, res.theta)
            return
        with self._lock:
            if epoch != self.team.epoch.get(mate, 0.0) or run != self._own_run:
                return      # aligned a map of an old frame: the teammate or I restarted meanwhile
            # all under the lock, so no restart can come between the check and the placement
            hist = self.histories.setdefault(mate, malign.TransformHistory(self.history_params))
            before = hist.accepted
            accepted = hist.update(res)
            self.last_result[mate] = res
            if accepted is not None and accepted != before:
                # (a non-finite result never reaches the history: above)
                self.team.set_aligned(mate, accepted, epoch)
                self._refresh()
        if res.ok:
            rospy.loginfo("merger: [%s] aligned: x %.3f y %.3f theta %.2f deg, %d inliers, "
                          "acceptance %.3f, %.0f ms%s", mate, res.x, res.y, math.degrees(res.theta),
                          res.inliers, res.acceptance, res.ms,
                          "" if accepted is not None else " (waiting for confirmation)")
        else:
            rospy.loginfo("merger: no alignment with [%s] yet (%s)", mate, res.reason)
        self._publish_diag()

    def _refresh(self):
        """Put every robot's newest partial map at its placement (caller holds the lock)."""
        placements = self._placements()
        placed, grids = {}, []
        for robot, place in placements.items():
            got = self.team.newest_map(robot)
            if place is None or got is None:
                self.global_map.remove(robot)
                continue
            grids.append(id(got[0]))
            how = self.team.how_placed(robot)
            if self._how.get(robot) != (place[1], how):
                rospy.loginfo("merger: [%s] placed %s", robot, {
                    "relay": "through [%s] (its placement composed with mine of it)" % place[1],
                    "known": "from the known start poses",
                    "reciprocal": "by its own placement of my map, inverted and checked on my maps",
                }.get(how, "by my own alignment"))
            self._how[robot] = (place[1], how)
            placed[robot] = place
            self.global_map.set(robot, got[0], place[0])
        self._how = {r: v for r, v in self._how.items() if r in placed}   # (placed again: logged)
        self._dirty = True
        key = (tuple(placed.items()), tuple(grids))   # robots() is sorted: the order is stable
        if key != self._contrib_key:
            self._contrib_key, self._contrib_dirty = key, True
        self._placed = placed
        # tf holds every placed robot, with a map here or not yet (known start poses)
        if placements != self._tf_placements:
            self._tf_placements = placements
            self._publish_tf()

    def _placements(self):
        """robot -> (pose, via) or None, for every robot of the team (robots() is sorted)."""
        return {r: self.team.placement(r) for r in self.team.robots()}

    def _publish_tf(self):
        """Static tf of ``_tf_placements`` (caller holds the lock)."""
        now = rospy.Time.now()
        tfs = [transform_msg(self.global_frame, self.map_frame, 0.0, 0.0, 0.0, now)]
        placed = set()
        for robot, place in self._tf_placements.items():
            if place is not None:
                tfs.append(transform_msg(self.global_frame, self.mate_frame(robot), *place[0], now))
                placed.add(robot)
        # tf listeners keep a static transform for good: a frame placed before and not now (its
        # placement was made in an ended map frame) is hung from unplaced_frame, which nothing
        # joins to global_frame, so lookups fail as before it was placed (the mutual-detection
        # filter then leaves that teammate alone) instead of using the old placement
        self._tf_placed |= placed
        unplaced = self._tf_placed - placed
        for robot in sorted(unplaced - self._tf_unplaced):
            rospy.loginfo("merger: [%s] is no longer placed: tf frame %s now hangs from %s (joined "
                          "to nothing) until it is placed again", robot, self.mate_frame(robot),
                          self.unplaced_frame)
        self._tf_unplaced = unplaced
        tfs += [transform_msg(self.unplaced_frame, self.mate_frame(r), 0.0, 0.0, 0.0, now)
                for r in sorted(unplaced)]
        self.tf_static.sendTransform(tfs)

    def _publish_diag(self):
        out = {}
        with self._lock:
            robots = sorted(set(self.team.robots()) | set(self.histories))
            places = {r: self.team.placement(r) for r in robots}
            hows = {r: self.team.how_placed(r) for r in robots}
            recips = {r: self.team.reciprocal.get(r) for r in robots}
            checks = dict(self.reciprocal_result)
        for mate in robots:
            place, h, r = places[mate], self.histories.get(mate), self.last_result.get(mate)
            rc = checks.get(mate)
            d = {"accepted": list(place[0]) if place is not None else None,
                 "how": hows[mate],
                 "via": (place[1] or None) if place is not None else None,
                 "aligned": list(h.accepted) if h is not None and h.accepted is not None else None,
                 "reciprocal": list(recips[mate][0]) if recips[mate] is not None else None,
                 "reciprocal_check": dict(rc.to_json_dict(), reason=rc.reason, wall_match=rc.wall_match,
                                          overlap_m2=rc.overlap_m2) if rc is not None else None,
                 "frame": self.mate_frame(mate), "rejected": h.rejected if h is not None else 0,
                 "last": r.to_json_dict() if r is not None else None,
                 "last_reason": r.reason if r is not None else ""}
            if mate in self.known_tf:
                d.update(known=True, last_reason="known start poses (~known_start_poses)")
            elif place is not None and place[1] and r is None:
                d["last_reason"] = "placed through [%s]" % place[1]
            elif hows[mate] == "reciprocal" and r is None:
                d["last_reason"] = "placed by its own placement of my map, inverted and checked here"
            out[mate] = d
        self.diag_pub.publish(String(data=json.dumps(out)))

    @quiet_at_shutdown
    def _on_timer(self, event):
        self._merge_and_publish()

    def _merge_and_publish(self):
        with self._lock:
            # what to relay goes out whether or not the global map can be rendered
            contribs = self.team.contributions() if self._contrib_dirty else None
            self._contrib_dirty = False
            began = self.map_start.began or 0
        if contribs is not None:
            self.contrib_pub.publish(contributions_to_msg(contribs, self.map_frame, rospy.Time.now(),
                                                          began))
            self._publish_diag()
        with self._lock:
            if not self._dirty:
                return
            self._dirty = False
            gm = self.global_map
            t0 = time.monotonic()
            try:
                grid = gm.render()
            except mmerge.MergeTooLargeError as e:
                self._render_failed(e)
                return
            self._render_error_logged = None
            bodies = self._body_centres() if self.clear_bodies else {}
        if grid is None:
            return
        for radius, centres in bodies.items():
            mmerge.clear_bodies(grid, centres, radius)
        self.pub.publish(grid_to_msg(grid, self.global_frame, rospy.Time.now()))
        rospy.logdebug("merger: global map %dx%d rendered in %.0f ms", grid.width, grid.height,
                       1000 * (time.monotonic() - t0))

    def _render_failed(self, err):
        """Log (at most every 30 s while it lasts) that the global map stays the last one published."""
        now = time.monotonic()
        if self._render_error_logged is not None and now - self._render_error_logged < 30.0:
            return
        self._render_error_logged = now
        placements = ", ".join("%s %dx%d at (%.1f m, %.1f m, %.1f deg)" % (
            src, grid.width, grid.height, pose[0], pose[1], math.degrees(pose[2]))
            for src, (grid, pose) in sorted(self.global_map.sources.items(), key=lambda kv: str(kv[0])))
        rospy.logerr("merger: global map not updated, the last one published stays: %s (~max_global_cells %d); "
                     "contributions: %s", err, self.global_map.max_cells, placements)

    def _on_align_service(self, req):
        try:
            res = malign.align(grid_from_msg(req.map_a), grid_from_msg(req.map_b), self.align_params)
        except ValueError as e:
            return AlignMapsResponse(ok=False, reason="bad input: %s" % e)
        return AlignMapsResponse(ok=res.ok, x=res.x, y=res.y, theta=res.theta, inliers=res.inliers,
                                 acceptance=res.acceptance, ms=res.ms, reason=res.reason)


def main():
    rospy.init_node("merger")
    MapMergerNode()
    rospy.spin()
