"""A teammate's placement of this robot's map, used the other way (no master: the nodes' logic
with stand-in topics). robot_1 aligned robot_2's map; robot_2's own alignment of robot_1's map
found nothing. robot_1's map_exchange sends its placement with the exchange, robot_2's
map_exchange puts it on robot_1/maps, and robot_2's merger checks its inverse on robot_2's own
maps and places robot_1 by it, or refuses it."""

import os

from devel_space import run_with_devel  # noqa: E402 (this folder is on sys.path)

HERE = os.path.dirname(os.path.abspath(__file__))

CHAIN_CHECK = r'''
import json, math, queue, sys, threading
sys.path.insert(0, @HERE@)
import numpy as np
import rospy
rospy.rostime.set_rostime_initialized(True)
rospy.Time.now = staticmethod(lambda: rospy.Time(30))
log = []
for level in ("loginfo", "logwarn", "logerr", "loginfo_throttle", "logwarn_throttle"):
    setattr(rospy, level, (lambda level: lambda *a: log.append(
        (a[1] if level.endswith("throttle") else a[0]) % tuple(
            a[2:] if level.endswith("throttle") else a[1:])))(level))
from mrslam import align as malign, exchange, merge as mmerge
from mrslam.geometry import compose, inverse
from mrslam.nodes import map_exchange as mx, map_merger as mm
from mrslam.nodes.rosconv import contributions_from_msg
from mrslam.relay import Contribution, MapStart, TeamMaps
from test_align_fixtures import make_building, make_pair

ga, gb, true, _ = make_pair(make_building(101), np.random.default_rng(3), 0.5)
mine, theirs = ga, gb          # robot_2's map, robot_1's map; true: robot_1's frame in robot_2's
E1, E2 = 1.7e9, 1.8e9          # the two robots' epochs

class Me:
    def __init__(self, prefix):
        self.prefix = prefix

class Pub:
    def __init__(self):
        self.sent = []
    def publish(self, msg):
        self.sent.append(msg)

class Mate:
    closed = busy = False
    def __init__(self, prefix):
        self.prefix, self.codec, self.maps_pub, self.map_pub = prefix, mx.Codec(), Pub(), Pub()

# ---- robot_1's map_exchange: the placement goes out after the map streams -------------------
n1 = mx.MapExchangeNode.__new__(mx.MapExchangeNode)
n1.me, n1._lock, n1.mode, n1.map_frame = Me("robot_1"), threading.RLock(), "single", "robot_1/map"
n1.schedule, n1.exchanges, n1.bytes_sent, n1.raw_bytes = exchange.ExchangeSchedule(0), 0, 0, 0
n1.packet_pub = Pub()
placed = inverse(true)         # robot_1's accepted placement of robot_2's map frame
contribs = [Contribution("robot_2", "", placed, 20.0, mine, "robot_1", E2)]
own1 = (theirs, "robot_1/map", 21.0, E1, contribs)
assert n1._placement_for("robot_2", own1) is contribs[0]
for other in (contribs[0]._replace(via="robot_0"), contribs[0]._replace(origin="robot_2")):
    assert n1._placement_for("robot_2", own1[:4] + ([other],)) is None    # not its own placement
assert n1._placement_for("robot_0", own1) is None
m2 = Mate("robot_2")
n1._exchange(m2, n1._streams("robot_2", own1), 22.0, n1._placement_for("robot_2", own1))
kinds = [p.kind for p in n1.packet_pub.sent]
assert kinds == [exchange.FULL, exchange.PLACEMENT], kinds      # robot_2's own map is not relayed
# with a relay: the placement right after the own map (a relay that fails cannot take it along)
relay = Contribution("robot_0", "", (1.0, 1.0, 0.0), 19.0, theirs, "robot_1", 1.6e9)
n1.packet_pub.sent.clear()
n1._exchange(m2, n1._streams("robot_2", own1[:4] + (contribs + [relay],)), 22.0, contribs[0])
assert [(p.kind, exchange.info(bytes(p.data)).source) for p in n1.packet_pub.sent] == [
    (exchange.FULL, "robot_1"), (exchange.PLACEMENT, "robot_2"), (exchange.FULL, "robot_0")]
n1.packet_pub.sent.clear()
n1._exchange(m2, n1._streams("robot_2", own1), 23.0, n1._placement_for("robot_2", own1))
assert any("its map frame is at" in t for t in log), log

# ---- robot_2's map_exchange: kept for its current map frame, on robot_1/maps ----------------
n2 = mx.MapExchangeNode.__new__(mx.MapExchangeNode)
n2.me, n2._lock, n2.epoch, n2._warned = Me("robot_2"), threading.RLock(), E2, set()
n2.table = {"robot_1": type("Entry", (), {"ip": "127.0.1.2"})()}
m1 = Mate("robot_1")
n2.mates = {"robot_1": m1}
full, plc = n1.packet_pub.sent
assert n2._accept_map("robot_1", bytes(plc.data))[2] is False     # before robot_1's map: no frame
assert any("its map here is of none" in t for t in log)
assert n2._accept_map("robot_1", bytes(full.data), "robot_1/map")[2]
assert n2._accept_map("robot_1", bytes(plc.data)) == ("", plc.seq, True)
def wire(msg):
    """msg as a subscriber gets it: serialized and read back (rospy's numpy serializer)."""
    import io
    from mrslam.nodes.rosconv import MapContributionsNp
    buf = io.BytesIO()
    msg.serialize(buf)
    return MapContributionsNp().deserialize(buf.getvalue())
m1.maps_pub.sent[-1] = wire(m1.maps_pub.sent[-1])
got = contributions_from_msg(m1.maps_pub.sent[-1], placements=True)
assert [(c.robot, c.grid is None, c.origin) for c in got] == [("robot_1", False, "robot_1"),
                                                              ("robot_2", True, "robot_1")], got
assert np.allclose(got[1].pose, placed) and got[1].epoch == E2 and got[1].stamp == 20.0
assert any("[robot_1] places my map frame at" in t for t in log)
maps_msg = m1.maps_pub.sent[-1]
# refused: a placement of someone else, one resting on another's alignment, an ended map frame
for kw, why in (({"source": "robot_0"}, "it places [robot_0], not me"),
                ({"origin": "robot_0"}, "names [robot_0]'s placement"),
                ({"epoch": E2 - 5.0}, "one of us restarted"),
                ({"frame_epoch": E1 - 5.0}, "in its map frame of epoch")):
    a = dict(source="robot_2", pose=placed, stamp=20.0, origin="robot_1", epoch=E2, frame_epoch=E1)
    a.update(kw)
    pkt = exchange.encode_placement(9, **a)
    log.clear()
    assert n2._accept_map("robot_1", pkt)[2] is False and any(why in t for t in log), (kw, log)
assert m1.maps_pub.sent[-1] is maps_msg and np.allclose(m1.codec.placement.pose, placed)
# the same placement again: nothing new to publish; exchanges without one: it is kept (it
# holds for the two map frames it was made in)
n = len(m1.maps_pub.sent)
assert n2._accept_map("robot_1", bytes(plc.data))[2] and len(m1.maps_pub.sent) == n
n1.packet_pub.sent.clear()
for k in range(3):
    n1._exchange(m2, n1._streams("robot_2", own1), 40.0 + 10 * k, None)
for pkt in n1.packet_pub.sent:
    assert n2._accept_map("robot_1", bytes(pkt.data), "robot_1/map")[2]
assert [c.robot for c in wire(m1.maps_pub.sent[-1]).contributions] == ["robot_1", "robot_2"]
n2.epoch = E2 + 1.0                   # robot_2's map frame began anew: not on robot_1/maps
assert [c.robot for c in n2._maps_msg(m1).contributions] == ["robot_1"]

# ---- robot_2's merger: checked on its own maps, then placed ---------------------------------
def merger():
    g = mm.MapMergerNode.__new__(mm.MapMergerNode)
    g.me, g.known, g._lock = Me("robot_2"), {"robot_0", "robot_1"}, threading.Lock()
    g.team, g.known_tf = TeamMaps("robot_2"), {}
    g.histories, g.last_result, g.reciprocal_offer, g.reciprocal_result = {}, {}, {}, {}
    g._checked = {}
    g.bodies, g._job_key, g._jobs, g.own, g.map_start, g._own_run = {}, {}, queue.Queue(), mine, MapStart(), 0
    g._dirty, g._placed, g._how, g._tf_placements, g._tf_placed, g._tf_unplaced = False, {}, {}, {}, set(), set()
    g._contrib_key, g._contrib_dirty, g._pending = None, False, {}
    g.global_map = mmerge.GlobalMap(0.05)
    g.global_map.set("robot_2", mine)
    g.global_frame, g.map_frame, g.unplaced_frame = "robot_2/Global_map", "robot_2/map", "robot_2/unplaced"
    g.mate_frame_format, g.align_params = "{self}/{mate}/map", malign.AlignParams()
    g.history_params = malign.HistoryParams()
    g.tf_static, g.diag_pub = type("TF", (), {"sendTransform": lambda _, tfs: None})(), Pub()
    return g

g = merger()
g._on_mate_maps(maps_msg, "robot_1")
assert g._jobs.get_nowait() == ("align", "robot_1") and g.team.placement("robot_1") is None
g._pending.clear()                    # (as the worker does when it takes a job)
g._check_offer("robot_1")             # (the worker, after its own alignment found nothing)
pose, via = g.team.placement("robot_1")
assert via == "" and g.team.how_placed("robot_1") == "reciprocal"
assert np.allclose(pose, true, atol=1e-9), (pose, true)
assert [r for r, c in g.global_map.sources.items() if r == "robot_1"], g.global_map.sources
diag = json.loads(g.diag_pub.sent[-1].data)["robot_1"]
assert diag["how"] == "reciprocal" and diag["reciprocal_check"]["acceptance"] > 0.9, diag
assert any("checked on my maps (acceptance" in t for t in log)
assert {c.robot: c.origin for c in g.team.contributions()} == {"robot_1": "robot_1"}
# the log says why before it says placed; the same offer on the same maps is checked once
said = [t for t in log if "checked on my maps (acceptance" in t or "placed by its own placement" in t]
assert "checked on my maps (acceptance" in said[0] and "placed by its own placement" in said[1], said
n = len(log)
g._check_offer("robot_1")
assert len(log) == n
# the same maps and offer again: nothing to align or check
g._on_mate_maps(maps_msg, "robot_1")
assert g._jobs.empty() and not any(g._pending.values())
# a check waiting is not queued twice, nor while an alignment waits (it does the check too);
# alignments are queued as they come
g._queue_alignment("robot_1", "check"); g._queue_alignment("robot_1", "check")
g._queue_alignment("robot_1"); g._queue_alignment("robot_1", "check"); g._queue_alignment("robot_1")
assert [g._jobs.get_nowait() for _ in range(3)] == [("check", "robot_1"), ("align", "robot_1"),
                                                    ("align", "robot_1")]
assert g._jobs.empty()
g._pending.clear()

# a wrong placement (0.6 m off): refused on robot_2's maps, nothing placed
g = merger()
bad = maps_msg.__class__()
bad.header, bad.map_began = maps_msg.header, maps_msg.map_began
bad.contributions = list(maps_msg.contributions)
import copy
wrong = copy.deepcopy(maps_msg.contributions[1])
wp = inverse(compose(true, (0.6, 0.0, 0.0)))
wrong.pose.x, wrong.pose.y, wrong.pose.theta = wp
bad.contributions[1] = wrong
log.clear()
g._on_mate_maps(bad, "robot_1")
g._check_offer("robot_1")
assert g.team.placement("robot_1") is None and g.team.how_placed("robot_1") is None
assert any("not using [robot_1]'s placement of my map: on my maps" in t for t in log), log
# ...and a right one after it places robot_1; a wrong one after that unplaces it again
g._on_mate_maps(maps_msg, "robot_1"); g._check_offer("robot_1")
assert g.team.how_placed("robot_1") == "reciprocal"
g._on_mate_maps(bad, "robot_1"); g._check_offer("robot_1")
assert g.team.placement("robot_1") is None

# a maps message without the placement (a map_exchange restarted alone) changes nothing;
# unplaced by a failing check and placed again by a passing one: logged again
g._on_mate_maps(maps_msg, "robot_1"); g._check_offer("robot_1")
assert g.team.how_placed("robot_1") == "reciprocal"
bare = maps_msg.__class__()
bare.header, bare.map_began, bare.contributions = maps_msg.header, maps_msg.map_began, maps_msg.contributions[:1]
g._on_mate_maps(bare, "robot_1")
assert g.team.how_placed("robot_1") == "reciprocal" and g.reciprocal_offer
g._on_mate_maps(bad, "robot_1"); g._check_offer("robot_1")
assert g.team.placement("robot_1") is None
log.clear()
g._on_mate_maps(maps_msg, "robot_1"); g._check_offer("robot_1")
assert g.team.how_placed("robot_1") == "reciprocal"
assert any("[robot_1] placed by its own placement of my map" in t for t in log), log

# a late message of robot_1's old map frame (its new map was seen, relayed, first): its
# placement was made in the old frame and is not taken for the new one
g = merger()
g.team.set_relays("robot_0", [Contribution("robot_1", "robot_0", (0.0, 0.0, 0.0), 25.0, theirs, "robot_0",
                                           E1 + 10.0)])
g._on_mate_maps(maps_msg, "robot_1")
assert not g.reciprocal_offer and g.team.placement("robot_1") is None

# the worker: a check job checks; an alignment job that finds nothing checks the offer after it
g = merger()
g._on_mate_maps(maps_msg, "robot_1")
calls = []
def no_alignment(a, b, p):
    calls.append("align")
    raise RuntimeError("(a stand-in that fails)")
mm.malign.align = no_alignment
assert list(g._jobs.queue) == [("align", "robot_1")]      # queued by the maps message
stop = iter([False, False, True])
mm.rospy.is_shutdown = lambda: next(stop)
g._pending.clear()
mm.MapMergerNode._worker.__wrapped__(g)
assert calls == ["align"] and g.team.how_placed("robot_1") == "reciprocal", (calls, g.team.reciprocal)
assert any("aligning [robot_1]'s map failed: (a stand-in that fails)" in t for t in log)

# made on a map older than robot_2's current one (its SLAM node restarted at 25 s): not used
g = merger()
g.map_start.update(25 * 10**9, 25 * 10**9); g.map_start.update(25 * 10**9, 26 * 10**9)
log.clear()
g._on_mate_maps(maps_msg, "robot_1")
assert not g.reciprocal_offer and any("made on a map older than my current one" in t for t in log)

# an own accepted alignment: the offer is not used, the own alignment places robot_1
g = merger()
g._on_mate_maps(maps_msg, "robot_1")
h = malign.TransformHistory(); h.accepted = compose(true, (0.01, 0.0, 0.0))
g.histories["robot_1"] = h
g.team.set_aligned("robot_1", h.accepted)
g._check_offer("robot_1")
assert g.team.how_placed("robot_1") == "aligned" and "robot_1" not in g.reciprocal_result
print("ok")
'''.replace("@HERE@", repr(HERE))


def test_a_teammates_placement_of_me_travels_is_checked_and_places_it():
    r = run_with_devel(CHAIN_CHECK, timeout=300)
    assert r.returncode == 0 and r.stdout.strip().endswith("ok"), r.stdout + r.stderr
