"""Publishing while a node shuts down (mrslam.nodes.shutdown): rospy closes every topic in its
pre-shutdown hooks, before rospy.is_shutdown() is true, while callbacks and the nodes' threads
may still publish. e2e_meet3 once logged "bad callback ... publish() to a closed topic" from
map_exchange's pose callback at the end of the test, and robot_table's and map_exchange's
timers logged such failures as errors. While shutting down that one exception is quiet; any
other failure, or a closed topic while the node runs, is still raised or logged."""

import pytest

from devel_space import run_with_devel  # noqa: E402 (this folder is on sys.path)

rospy = pytest.importorskip("rospy")


@pytest.fixture
def shutdown(monkeypatch):
    state = {"requested": False}
    monkeypatch.setattr(rospy.core, "is_shutdown_requested", lambda: state["requested"])
    return state


def _closed(*_args):
    raise rospy.ROSException("publish() to a closed topic")


def test_quiet_at_shutdown_drops_a_closed_topic_only_while_shutting_down(shutdown):
    from mrslam.nodes.shutdown import quiet_at_shutdown, shutting_down
    wrapped = quiet_at_shutdown(_closed)
    assert not shutting_down()
    with pytest.raises(rospy.ROSException):
        wrapped("msg")
    shutdown["requested"] = True
    assert shutting_down()
    assert wrapped("msg") is None


def test_quiet_at_shutdown_lets_other_errors_through_even_while_shutting_down(shutdown):
    from mrslam.nodes.shutdown import quiet_at_shutdown

    @quiet_at_shutdown
    def broken():
        raise ValueError("a bug")
    shutdown["requested"] = True
    with pytest.raises(ValueError):
        broken()


def test_quiet_at_shutdown_keeps_the_result_and_the_name():
    from mrslam.nodes.shutdown import quiet_at_shutdown

    def cb(msg, mate):
        return (msg, mate)
    wrapped = quiet_at_shutdown(cb)
    assert wrapped("m", mate="robot_1") == ("m", "robot_1") and wrapped.__name__ == "cb"


NODES_CHECK = r'''
import types
import rospy
from mrslam.nodes import map_exchange as mx, map_merger as mm, robot_table as rt

shutting = [False]
rospy.core.is_shutdown_requested = lambda: shutting[0]
errors = []
rospy.logerr = lambda *a: errors.append(a)
rospy.logerr_throttle = lambda *a: errors.append(a)

def closed(*_a, **_k):
    raise rospy.ROSException("publish() to a closed topic")

def raises(fn, *a):
    try:
        fn(*a)
    except rospy.ROSException:
        return True
    return False

# map_exchange: a teammate's topic (pose callback, received maps)
mate = types.SimpleNamespace(closed=False)
pub = types.SimpleNamespace(publish=closed)
assert raises(mx.MapExchangeNode._publish, mate, pub, object()), "running: not raised"
shutting[0] = True
mx.MapExchangeNode._publish(mate, pub, object())
shutting[0] = False
mate.closed = True
mx.MapExchangeNode._publish(mate, pub, object())   # the teammate departed: quiet too

# map_exchange: the ack of a received packet
ex = mx.MapExchangeNode.__new__(mx.MapExchangeNode)
ex.me = types.SimpleNamespace(prefix="robot_0")
ex._accept_map = lambda prefix, data, frame: ("robot_1", 3, True)
ex.ack_pub = pub
packet = types.SimpleNamespace(receiver="robot_0", sender="robot_1", data=b"", header=types.SimpleNamespace(frame_id=""))
assert raises(ex._on_packet_msg, packet, "robot_1"), "running: ack not raised"
shutting[0] = True
ex._on_packet_msg(packet, "robot_1")
shutting[0] = False

# map_exchange: a timer (logged, never raised)
ex._publish_stats = closed
guarded = mx._guarded("stats")(lambda: ex._publish_stats())
guarded()
assert len(errors) == 1, errors
shutting[0] = True
guarded()
assert len(errors) == 1, errors
shutting[0] = False

# merger: the merge timer
mg = mm.MapMergerNode.__new__(mm.MapMergerNode)
mg._merge_and_publish = closed
assert raises(mg._on_timer, None), "running: merge timer not raised"
shutting[0] = True
mg._on_timer(None)
shutting[0] = False

# robot_table: its two timers log failures
tb = rt.RobotTableNode.__new__(rt.RobotTableNode)
tb._tick = closed
tb._publish_wifi = closed
tb._on_tick(None)
tb._on_wifi(None)
assert len(errors) == 3, errors
shutting[0] = True
tb._on_tick(None)
tb._on_wifi(None)
assert len(errors) == 3, errors
print("ok")
'''


def test_the_nodes_are_quiet_about_closed_topics_only_while_shutting_down():
    p = run_with_devel(NODES_CHECK)
    assert p.returncode == 0 and p.stdout.strip().endswith("ok"), p.stdout + p.stderr
