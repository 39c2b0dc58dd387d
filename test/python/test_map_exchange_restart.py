"""map_exchange's own-map logic across a restart of the node alone (no master: rospy's
parameter calls and the master lookup are stand-ins). What a run leaves on the parameter server
(``~own_map_state``), what the next run takes up from it, and in which order: the wired
behaviour is in test_multimaster.py (steps 6 and 7)."""

from devel_space import run_with_devel  # noqa: E402 (this folder is on sys.path)

NODE_CHECK = r'''
import json, os, tempfile, threading
import rosgraph, rospy
rospy.rostime.set_rostime_initialized(True)
from nav_msgs.msg import OccupancyGrid
from mrslam.nodes import map_exchange as mx
from mrslam.relay import MapStart

PARAM = "~own_map_state"
server, log, calls = {}, [], []      # the parameter server; log lines; set_param calls
uris = {"/robot_0/slam_node": "http://127.0.1.1:40001/"}
fail_set = [False]

def set_param(name, value):
    calls.append((name, value, current[0].epoch))   # the epoch teammates could see meanwhile
    if fail_set[0]:
        raise OSError("connection refused")
    server[name] = json.loads(json.dumps(value))     # what XML-RPC would hand back

class Master:
    def __init__(self, caller):
        pass
    def lookupNode(self, name):
        if name not in uris:
            raise rosgraph.MasterError("unknown node [%s]" % name)
        return uris[name]

rospy.get_param = lambda name, default=None: server.get(name, default)
rospy.set_param = set_param
rospy.resolve_name = lambda name: "/robot_0/map_exchange/" + name.lstrip("~")
rosgraph.Master = Master
for level in ("loginfo", "logwarn", "logerr", "logwarn_throttle", "logerr_throttle"):
    setattr(rospy, level, (lambda level: lambda *a: log.append(
        (level, (a[1] if level.endswith("throttle") else a[0]) % tuple(
            a[2:] if level.endswith("throttle") else a[1:]))))(level))
current = [None]

def node(wall_clock):
    """A map_exchange as its __init__ leaves it, started when time.time() was wall_clock."""
    n = mx.MapExchangeNode.__new__(mx.MapExchangeNode)
    current[0] = n
    n._lock = threading.RLock()
    n.epoch = wall_clock
    n.own_map = n.own_grid = None
    n.map_start = MapStart()
    n._own_lock = threading.Lock()
    n._publisher_seen = (None, "")
    n._contributions_ahead = None
    n.contributions = []
    n.mates = {}
    n.epoch_file = EPOCH_FILE
    n._take_up_saved_state()
    return n

EPOCH_FILE = os.path.join(tempfile.mkdtemp(), "ros_home", "mrslam", "robot_0.epoch")
S = 10 ** 9
def own(began, stamp, caller="/robot_0/slam_node"):
    m = OccupancyGrid()
    m.info.width, m.info.height, m.info.resolution, m.data = 2, 2, 0.05, [-1, 0, 100, -1]
    m.info.origin.orientation.w = 1.0
    m.info.map_load_time = rospy.Time(nsecs=began)
    m.header.stamp = rospy.Time(nsecs=stamp)
    m._connection_header = {"callerid": caller}
    return m

def said(what):
    return [t for _, t in log if what in t]

# 1. a first run: nothing saved; every own map leaves its state, known to keep the time from
#    the second map on
a = node(1000.0)
assert a.epoch == 1000.0 and a._saved is None and calls == []
a._on_own_map(own(50 * S + 7, 50 * S + 7))
a._on_own_map(own(50 * S + 7, 55 * S))
st = server[PARAM]
assert st["keeps"] and st["began"] == str(50 * S + 7) and st["stamp"] == str(55 * S), st
assert st["publisher"] == "http://127.0.1.1:40001/" and st["epoch"] == 1000.0, st

# 2. restarted alone, with the wall clock behind the last run's: the epoch floor first; the
#    latched map of the same SLAM process takes the old epoch up again
b = node(900.0)
assert b.epoch > 1000.0 and server[PARAM]["floor"] == b.epoch, (b.epoch, server[PARAM])
assert server[PARAM]["epoch"] == 1000.0          # what the next run may still take up
b._on_own_map(own(0, 56 * S))                    # a map without a start tells nothing yet
assert b._saved is not None
b._on_own_map(own(50 * S + 7, 55 * S))
assert b.epoch == 1000.0 and b._saved is None and said("keeping its map frame")
assert b.map_start.keeps and server[PARAM]["epoch"] == 1000.0

# 3. its SLAM node restarts: the new epoch is saved before teammates can see it; a teammate's
#    placement of the old map frame goes, and the teammate's maps topic is published without it
from mrslam.relay import Contribution
published = []
class Mate:
    prefix, closed = "robot_1", False
    def __init__(self):
        self.codec = mx.Codec()
        self.maps_pub = type("Pub", (), {"publish": lambda _, msg: published.append(msg)})()
mate = Mate()
mate.codec.placement = Contribution("robot_0", "", (1.0, 2.0, 0.3), 55.0, None, "robot_1", b.epoch)
b.mates = {"robot_1": mate}
assert [c.robot for c in b._maps_msg(mate).contributions] == ["robot_0"]
rospy.Time.now = staticmethod(lambda: rospy.Time(81))
calls.clear()
b._on_own_map(own(80 * S, 80 * S))
name, state, visible = calls[-1]
assert state["epoch"] > 1000.0 and visible == 1000.0, calls[-1]
assert b.epoch == state["epoch"] and said("my SLAM map began anew")
assert mate.codec.placement is None and len(published) == 1 and not published[0].contributions
b.mates = {}
new_epoch = b.epoch

# 4. restarted again, but the SLAM node is another process under the same name (a simulator
#    restarted from the same time gives the same first stamp): a new epoch above all before
uris["/robot_0/slam_node"] = "http://127.0.1.1:40999/"
c = node(900.0)
c._on_own_map(own(80 * S, 81 * S))
assert c.epoch > new_epoch and said("not the one my last run had"), c.epoch

# 5. the publisher cannot be looked up: never taken for the saved map
server[PARAM] = dict(server[PARAM], publisher="http://127.0.1.1:40999/", keeps=True)
d = node(900.0)
d._on_own_map(own(80 * S, 81 * S, caller="/robot_0/other_slam"))
assert d.epoch > c.epoch and said("cannot look up [/robot_0/other_slam]")

# 6. a malformed saved state: logged, ignored, a new epoch
server[PARAM] = {"began": "12", "stamp": "x", "keeps": True, "publisher": "", "epoch": 1.0}
e = node(2000.0)
assert e.epoch > d.epoch and e._saved is None and said("ignoring /robot_0/map_exchange/own_map_state")

# 7. the master gone: the state cannot be kept, the node carries on with its maps
fail_set[0] = True
e._on_own_map(own(90 * S, 90 * S))
e._on_own_map(own(90 * S, 91 * S))
assert e.own_map.header.stamp == rospy.Time(nsecs=91 * S) and e.map_start.keeps
assert said("cannot keep my map's state")
fail_set[0] = False

# 8. the whole robot rebooted (a new master: nothing on the parameter server) with its clock
#    behind (no RTC, no NTP yet): the epoch on disk still puts its new map frame after the old
used = max(v for _, st, _ in calls for v in (st["epoch"], st["floor"]))
assert float(open(EPOCH_FILE).read()) >= used
server.clear()
f = node(500.0)
assert f.epoch > used, (f.epoch, used)
assert float(open(EPOCH_FILE).read()) == f.epoch
#    a renewal is on disk before teammates can see it
f._on_own_map(own(95 * S, 95 * S)); f._on_own_map(own(95 * S, 96 * S))
f._on_own_map(own(99 * S, 99 * S))
assert said("my SLAM map began anew") and float(open(EPOCH_FILE).read()) == f.epoch
# 9. a malformed epoch file: logged, the clock alone; an unwritable one: logged, no harm
with open(EPOCH_FILE, "w") as fh:
    fh.write("tomorrow")
server.clear()
g = node(3000.0)
assert g.epoch == 3000.0 and said("is no epoch")
EPOCH_FILE = "/proc/mrslam-cannot-be-here/robot_0.epoch"
h = node(4000.0)
assert h.epoch == 4000.0 and said("cannot keep my epoch in /proc/mrslam-cannot-be-here")
# 10. a malformed own map (its size against its data, no cells, cell values beyond 0..100)
#     never begins a map frame: logged, the last good map and its epoch stay
server.clear()
EPOCH_FILE = os.path.join(tempfile.mkdtemp(), "robot_0.epoch")
k = node(5000.0)
k._on_own_map(own(100 * S, 100 * S)); k._on_own_map(own(100 * S, 101 * S))
good, epoch = k.own_map, k.epoch
bad = own(200 * S, 200 * S); bad.info.width = 3
empty = own(201 * S, 201 * S); empty.info.width = empty.info.height = 0; empty.data = []
wild = own(202 * S, 202 * S); wild.data = [127, 0, -100, -1]
for m in (bad, empty, wild):
    k._on_own_map(m)
    assert k.own_map is good and k.epoch == epoch and k.map_start.began == 100 * S, m.info
assert len(said("ignoring a malformed")) == 3 and not said("began anew (map_load_time 20")
grid, frame, stamp, ep, _ = k._current_map()       # what goes out: the last good map, checked once
assert grid.data.tolist() == [[-1, 0], [100, -1]] and ep == epoch and stamp == 101.0
k2 = node(6000.0)
k2._on_own_map(bad)
assert said("(no map yet)") and k2._current_map() == (None,) * 5
print("ok")
'''


def test_map_exchange_takes_up_its_own_map_again_only_when_it_is_the_same_one():
    p = run_with_devel(NODE_CHECK)
    assert p.returncode == 0 and p.stdout.strip().endswith("ok"), p.stdout + p.stderr
