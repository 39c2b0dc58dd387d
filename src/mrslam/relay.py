"""Which partial map of every teammate to merge, and where: the ROS-free core of relaying.

Every robot merges *partial* maps only, each exactly once, each with its own
placement (issue 5, "three robots where robot_0 never meets robot_2"):

* a teammate j's own partial map arrives directly (``set_direct``) and is aligned
  to this robot's partial map; the accepted transform places j (``set_aligned``);
* j also relays the partial maps of robots it has placed, with its placement of
  each in j's map frame (``set_relays``): robot k, never met, is placed through j
  (this robot's placement of j composed with j's of k);
* given start poses (``known``) place a robot without alignment;
* a teammate j that placed this robot's map itself (its own alignment, or the start poses)
  says where (``set_reciprocal``): the inverse places j here when this robot's own alignment
  of j's map finds nothing, once it passes a check on this robot's own maps (the merger's
  :func:`mrslam.align.check_placement`). Its origin is j: it rests on j's alignment.

Relaying partial maps with their placements, instead of the seed's merged
global map, keeps two errors out: a robot never aligns a map that holds its own
walls (placed by the sender's estimate, which would confirm whatever placement
put them there), and no cells are merged twice (a teammate's global map holds a
copy of one's own map).

A robot placed several ways is placed by, in this order: the known start poses,
its own accepted alignment, the teammate's checked placement of this robot (inverted),
a relay through a teammate that is itself placed directly (any of the three). Among relays the one used before is kept, so the
placement does not hop between teammates' estimates. Every placement names its
origin, the robot whose own alignment it rests on; a relay whose origin is this
robot is refused, so no placement comes back to the robot it started from. The
map merged for a robot is the newest copy (by the owner's stamp) of its partial
map, received directly or relayed: all copies of one epoch are in that robot's
map frame, so any placement of that epoch fits it.

Epochs: a robot that restarts begins a new map frame (its map_exchange's start
time, carried with every copy of its map and every placement of it). Only the
newest epoch of a robot counts: older copies of its map, alignments made on
them and relayed placements of them are ignored from the moment a newer one is
seen anywhere (``set_direct`` and ``set_relays`` return the robots whose epoch
advanced, so the merger can restart their transform histories), and a relay
counts only while this robot's placement of the relaying teammate belongs to
that teammate's newest epoch too.
"""

from collections import namedtuple

from .geometry import compose

# robot: whose partial map; via: "" when placed by this robot itself, else the teammate the
# placement comes through; pose: of robot's map frame (in the map frame of whoever holds it);
# stamp [s]: when the robot made the map (0 unknown); grid: mrslam.mapio.Grid; origin: the
# robot whose own alignment (or known start poses) the placement rests on, "" if unknown;
# epoch: when the robot's map frame began (0 unknown)
Contribution = namedtuple("Contribution", "robot via pose stamp grid origin epoch", defaults=("", 0.0))


def relays_for(receiver, contributions):
    """The contributions to relay to `receiver`: not its own map, nor one placed through it or
    resting on its own alignment (it has those, and would refuse the last)."""
    return [c for c in contributions if receiver not in (c.robot, c.via, c.origin)]


class MapStart:
    """Tells when this robot's own SLAM map began anew (its SLAM node restarted).

    mrslam's SLAM node keeps ``info.map_load_time`` at the stamp of the scan its map began
    with, for the whole run (map_server's "when the map was loaded"); a restarted node begins
    a new map, in a new map frame, with a new time. Other SLAM nodes set it to the time of each
    update (slam_karto) or leave it 0, and a new value at every update is no restart. So
    changes count only once the SLAM node is known to keep the time: two maps with different
    stamps and the same map_load_time (a latched map delivered twice proves nothing). Then a
    map is a new one if its map_load_time differs, or if it is the same but its stamp went back
    (a node restarted on a bag played again from its start: the same first scan; a running
    node drops scans older than its last).

    Times are integer nanoseconds (``rospy.Time.to_nsec()``): compared exactly, as the SLAM
    node set them (seconds as floats do not survive a round trip through ``rospy.Time``).
    ``update(began, stamp, publisher)`` returns True when the map began anew; `publisher`
    names the process that sent the map (its node's XML-RPC URI), for ``carried_on_by``.

    A node that holds a MapStart and restarts alone can know its map again: ``state`` is what
    to leave behind (on the parameter server), ``from_state`` reads it back and
    ``carried_on_by`` tells whether a map is the same one, from the same SLAM process.
    """

    def __init__(self):
        self.began = None      # map_load_time of the last map [ns]
        self.stamp = None      # its header stamp [ns]
        self.keeps = False     # the SLAM node keeps map_load_time for a whole map
        self.publisher = ""    # who sent the last map ("" unknown)

    def update(self, began, stamp, publisher=""):
        began, stamp = int(began), int(stamp)
        if began <= 0:         # not set: nothing can be told
            return False
        renewed = self.keeps and (began != self.began or stamp < self.stamp)
        if self.began is not None and began == self.began and stamp != self.stamp:
            self.keeps = True
        self.began, self.stamp, self.publisher = began, stamp, str(publisher)
        return renewed

    def same_frame(self, began):
        """False if `began` (a map_load_time [ns], 0 unknown) names another map than the last one."""
        return not self.keeps or int(began) <= 0 or int(began) == self.began

    # ---- carried over a restart of the node that holds it --------------------------------
    EPOCH_MAX = 1e11           # epochs are wall-clock seconds: anything beyond is corrupt

    @classmethod
    def valid_epoch(cls, epoch, zero_ok=False):
        """True for an epoch a map frame can have: wall-clock seconds below EPOCH_MAX (nan is
        not); 0 ("none given", as packets and contributions may carry) only with ``zero_ok``."""
        return (0.0 <= epoch if zero_ok else 0.0 < epoch) and epoch < cls.EPOCH_MAX

    def state(self, epoch, floor=None):
        """What a restarted holder needs to know this map again: this map and its `epoch`, and
        `floor` (default `epoch`), the newest epoch any run used. Nanoseconds as strings
        (XML-RPC integers are 32 bits)."""
        return {"began": str(self.began or 0), "stamp": str(self.stamp or 0), "keeps": self.keeps,
                "publisher": self.publisher, "epoch": float(epoch),
                "floor": float(epoch if floor is None else max(floor, epoch))}

    @classmethod
    def from_state(cls, state):
        """(MapStart, epoch, floor) of a ``state``; ValueError if it is malformed."""
        try:
            began, stamp = int(state["began"]), int(state["stamp"])
            epoch = float(state["epoch"])
            floor = float(state.get("floor", epoch))
            keeps, publisher = state["keeps"], state["publisher"]
        except (TypeError, KeyError, ValueError, OverflowError, AttributeError) as e:
            raise ValueError("malformed map state %r (%s)" % (state, e)) from None
        if (began < 0 or stamp < 0 or not isinstance(keeps, bool) or not isinstance(publisher, str)
                or not all(cls.valid_epoch(v) for v in (epoch, floor)) or floor < epoch):
            raise ValueError("malformed map state %r" % (state,))
        m = cls()
        m.began, m.stamp, m.keeps, m.publisher = began or None, stamp or None, keeps, publisher
        return m, epoch, floor

    def carried_on_by(self, began, stamp, publisher):
        """True if the map (began, stamp) [ns] from `publisher` is this one carried on: a SLAM
        node known to keep map_load_time, the same process, the same map_load_time and a stamp
        that did not go back, so the same map frame. False for another map (the SLAM node
        restarted, a simulator or bag started again) or when the publisher is unknown."""
        return (self.keeps and bool(publisher) and publisher == self.publisher
                and int(began) == self.began and int(stamp) >= self.stamp)


class TeamMaps:
    def __init__(self, me, known=None):
        self.me = me
        self.known = dict(known or {})   # robot -> pose, given start poses
        self.direct = {}                 # robot -> (grid, stamp) received from it
        self.aligned = {}                # robot -> (pose accepted by this robot's alignment, epoch)
        self.reciprocal = {}             # robot -> (pose from robot's own placement of this robot's
                                         # map, inverted and checked here, robot's epoch)
        self.epoch = {}                  # robot -> newest epoch seen of its map frame
        self.first_epoch = {}            # robot -> first epoch seen (known start poses hold for it)
        self.relays = {}                 # via -> {robot: Contribution, pose in via's map frame}
        self._via = {}                   # robot -> teammate its relayed placement came through

    # ---- input ----------------------------------------------------------------------
    def _see(self, robot, epoch):
        """Note an epoch of robot's map frame; True if it is newer than one seen before."""
        if robot not in self.epoch:
            self.epoch[robot] = self.first_epoch[robot] = epoch
            return False
        if epoch > self.epoch[robot]:
            self.epoch[robot] = epoch
            return True
        return False

    def _current(self, robot, epoch):
        return epoch == self.epoch.get(robot, 0.0)

    def set_direct(self, robot, grid, stamp=0.0, epoch=0.0):
        """A partial map received from the robot itself; returns {robot} if it restarted."""
        if robot == self.me:
            return set()
        restarted = self._see(robot, float(epoch))
        if self._current(robot, float(epoch)):
            self.direct[robot] = (grid, float(stamp), float(epoch))
        return {robot} if restarted else set()

    def set_aligned(self, robot, pose, epoch=None):
        """This robot's accepted alignment of robot's map (of `epoch`, default the newest)."""
        if robot != self.me:
            self.aligned[robot] = (tuple(pose), self.epoch.get(robot, 0.0) if epoch is None
                                   else float(epoch))

    def set_reciprocal(self, robot, pose, epoch=None):
        """Place robot by its own placement of this robot's map (`pose`: already inverted, the
        pose of robot's map frame in this one's, and checked), made in robot's map frame of
        `epoch` (default the newest); None forgets it."""
        if robot == self.me:
            return
        if pose is None:
            self.reciprocal.pop(robot, None)
        else:
            self.reciprocal[robot] = (tuple(pose), self.epoch.get(robot, 0.0) if epoch is None
                                      else float(epoch))

    def restart_own(self):
        """This robot's own map began anew (its SLAM node restarted): its map frame is a new one.

        Every placement in the old frame goes: its own alignments, the teammates' placements of
        it and the given start poses (the
        new map begins wherever the robot was, not at its start pose); placements relayed
        through a teammate go with them (they are composed with this robot's placement of that
        teammate). The teammates' maps and what they relay (poses in their own frames) are kept,
        ready to be aligned to the new map.
        """
        self.aligned.clear()
        self.reciprocal.clear()
        self.known.clear()
        self._via.clear()

    def set_relays(self, via, contributions):
        """Replace what teammate `via` relays.

        Its own map and this robot's are not relays, and neither is a placement that rests on
        this robot's own alignment (its origin is this robot): taking that back would close a
        loop of relays (after a restart, say) that nothing anchors any more.
        """
        self.relays[via] = {c.robot: c for c in contributions
                            if c.robot not in (self.me, via) and c.origin != self.me}
        return {c.robot for c in self.relays[via].values() if self._see(c.robot, float(c.epoch))}

    # ---- output ---------------------------------------------------------------------
    def robots(self):
        """Every other robot some partial map or placement is known of, sorted."""
        out = set(self.known) | set(self.direct) | set(self.aligned) | set(self.reciprocal)
        for rel in self.relays.values():
            out |= set(rel)
        out.discard(self.me)
        return sorted(out)

    def _direct_placement(self, robot):
        """(pose, how) of robot placed without a relay: how is "known", "aligned" or
        "reciprocal"; None if it is not."""
        if robot in self.known:
            # a start pose given beforehand is that of the robot's first run: after a restart
            # somewhere else it no longer holds, and the robot stays unplaced
            if self.epoch.get(robot) == self.first_epoch.get(robot):
                return self.known[robot], "known"
            return None
        for how, table in (("aligned", self.aligned), ("reciprocal", self.reciprocal)):
            got = table.get(robot)
            if got is not None and self._current(robot, got[1]):
                return got[0], how
        return None

    def _own_placement(self, robot):
        got = self._direct_placement(robot)
        return got[0] if got is not None else None

    def how_placed(self, robot):
        """"known", "aligned", "reciprocal" (placed without a relay, see :meth:`placement`),
        "relay" or None (not placed)."""
        got = self._direct_placement(robot)
        if got is not None:
            return got[1]
        return "relay" if self.placement(robot) is not None else None

    def placement(self, robot):
        """(pose of robot's map frame in this robot's map frame, via) or None if not placed."""
        own = self._own_placement(robot)
        if own is not None:
            return own, ""
        vias = [v for v in sorted(self.relays) if robot in self.relays[v]
                and self._current(robot, self.relays[v][robot].epoch)
                and self._own_placement(v) is not None]
        if not vias:
            return None
        via = self._via.get(robot)
        if via not in vias:
            via = vias[0]
            self._via[robot] = via
        return compose(self._own_placement(via), self.relays[via][robot].pose), via

    def newest_map(self, robot):
        """(grid, stamp) of the newest copy of robot's partial map, or None. Ties: direct."""
        d = self.direct.get(robot)
        best = d[:2] if d is not None and self._current(robot, d[2]) else None
        for v in sorted(self.relays):
            c = self.relays[v].get(robot)
            if c is not None and self._current(robot, c.epoch) and (best is None or c.stamp > best[1]):
                best = (c.grid, c.stamp)
        return best

    def contributions(self):
        """[Contribution] of every placed robot with a map, poses in this robot's map frame."""
        out = []
        for robot in self.robots():
            place, got = self.placement(robot), self.newest_map(robot)
            if place is not None and got is not None:
                via = place[1]
                origin = ((self.relays[via][robot].origin or via) if via else
                          robot if self.how_placed(robot) == "reciprocal" else self.me)
                out.append(Contribution(robot, via, place[0], got[1], got[0], origin,
                                        self.epoch.get(robot, 0.0)))
        return out
