"""Robot-to-robot TCP transport on per-robot loopback addresses (mrslam.transport)."""
import socket
import threading
import time

import numpy as np
import pytest

from mrslam import exchange, transport
from mrslam.exchange import MapReceiver, MapSender
from mrslam.mapio import Grid
from mrslam.transport import PacketClient, PacketServer, TransportError

HOST = "127.0.1.41"


def _grid(v=0):
    d = np.full((50, 60), -1, np.int8)
    d[5:45, 5:55] = v
    return Grid(d, 0.05, (0, 0, 0))


@pytest.fixture
def server():
    rx = MapReceiver()
    poses = []

    def on_map(sender, pkt):
        _, seq, ok = rx.receive(pkt)
        return seq, ok

    srv = PacketServer(HOST, 0, on_map, lambda *a: poses.append(a), timeout=2.0).start()
    yield srv, rx, poses
    srv.close()


def test_maps_and_poses_cross(server):
    srv, rx, poses = server
    tx = MapSender()
    cli = PacketClient(HOST, srv.address[1], "robot_0", timeout=2.0)
    for v in (0, 30, 100):
        seq, pkt = tx.next_packet(_grid(v))
        got_seq, ok = cli.send_map(pkt)
        tx.on_ack(got_seq, ok)
        assert ok and got_seq == seq
        np.testing.assert_array_equal(rx.latest.data, _grid(v).data)
    assert exchange.peek(tx.next_packet(_grid(5))[1])[0] == exchange.DELTA
    assert cli.send_pose(12.5, 1.0, 2.0, 0.5)
    assert poses == [("robot_0", 12.5, 1.0, 2.0, 0.5)]


def test_refused_then_backoff_then_reconnect():
    port = _free_port()
    clock = [0.0]
    cli = PacketClient(HOST, port, "robot_0", timeout=1.0, backoff_initial=0.5, clock=lambda: clock[0])
    with pytest.raises(TransportError):
        cli.send_map(b"x")
    assert not cli.ready()
    with pytest.raises(TransportError, match="backing off"):
        cli.send_map(b"x")
    clock[0] = 0.6
    srv = PacketServer(HOST, port, lambda s, p: (7, True)).start()
    try:
        assert cli.send_map(b"anything") == (7, True)
    finally:
        srv.close()


def test_silent_peer_times_out_quickly():
    lst = socket.socket()
    lst.bind((HOST, 0))
    lst.listen(1)
    cli = PacketClient(HOST, lst.getsockname()[1], "robot_0", timeout=0.5)
    t0 = time.monotonic()
    with pytest.raises(TransportError):
        cli.send_map(b"x" * 100)
    assert time.monotonic() - t0 < 2.0
    lst.close()


def test_peer_dying_mid_transfer_is_an_error_not_a_hang(server):
    srv, rx, _ = server
    # a peer that closes after reading the header
    lst = socket.socket()
    lst.bind((HOST, 0))
    lst.listen(1)

    def half():
        c, _ = lst.accept()
        c.recv(8)
        c.close()
    threading.Thread(target=half, daemon=True).start()
    cli = PacketClient(HOST, lst.getsockname()[1], "robot_0", timeout=1.0)
    with pytest.raises(TransportError):
        cli.send_map(exchange.encode(_grid(), 1))
    lst.close()


def test_oversized_and_garbage_frames_are_dropped_server_survives(server):
    srv, rx, _ = server
    for raw in (b"GARBAGE-GARBAGE", transport.FRAME.pack(b"MRST", 1, 0, 1 << 31)):
        with socket.create_connection(srv.address, timeout=1) as s:
            s.sendall(raw)
            s.settimeout(2)
            assert s.recv(100) == b""
    cli = PacketClient(HOST, srv.address[1], "robot_0", timeout=2.0)
    assert cli.send_map(exchange.encode(_grid(), 1)) == (1, True)


def test_handler_exception_answers_not_ok():
    def boom(s, p):
        raise RuntimeError("bug")
    srv = PacketServer(HOST, 0, boom).start()
    try:
        assert PacketClient(HOST, srv.address[1], "r").send_map(b"p") == (0, False)
    finally:
        srv.close()


def _free_port():
    s = socket.socket()
    s.bind((HOST, 0))
    p = s.getsockname()[1]
    s.close()
    return p


def test_clock_offset_follows_the_smallest_delay():
    c = transport.ClockOffset(window=5)
    assert c.offset == 0.0 and c.local(12.0) == 12.0          # nothing seen: stamps as they are
    for stamp, delay in ((100.0, 0.3), (100.2, 0.05), (100.4, 0.9)):
        c.update(stamp + 315.0 + delay, stamp)                  # its clock 315 s behind mine
    assert c.offset == pytest.approx(315.05)
    assert c.local(100.4) == pytest.approx(415.45)             # a late pose keeps its age (0.85 s)
    for k in range(5):                                          # its clock steps 300 s forward
        c.update(500.0 + k, 500.0 + k - 15.0 - 0.01)
    assert c.offset == pytest.approx(15.01)                    # followed at once
    c = transport.ClockOffset(window=50, settle=5)
    for k in range(20):
        c.update(100.0 + k, 100.0 + k - 0.02)                  # a common clock, 20 ms delay
    for k in range(4):                                          # it steps 30 s back (a reboot)
        assert c.update(120.0 + k, 90.0 + k - 0.02) == pytest.approx(0.02)   # one late pose or four
    assert c.update(124.0, 94.0 - 0.02) == pytest.approx(30.02)             # five: followed
    with pytest.raises(ValueError):
        transport.ClockOffset(window=0)


TCP_POSE_CHECK = r'''
import threading
import rospy
rospy.rostime.set_rostime_initialized(True)
from mrslam.nodes import map_exchange as mx

log, published = [], []
rospy.logwarn = lambda fmt, *a: log.append(fmt % a if a else fmt)
now = [0.0]
rospy.Time.now = staticmethod(lambda: rospy.Time.from_sec(now[0]))

class Mate:
    closed = False
    pose_pub = None
    def __init__(self):
        self.codec = mx.Codec()

n = mx.MapExchangeNode.__new__(mx.MapExchangeNode)
n._lock = threading.RLock()
n.mates = {"robot_1": Mate()}
n._publish = lambda m, pub, msg: published.append(msg)

# robot_1's clock is 315 s behind: its poses are restamped on mine, one warning
for k in range(10):
    now[0] = 415.0 + 0.2 * k + 0.01
    n._on_tcp_pose("robot_1", 100.0 + 0.2 * k, 1.0, 2.0, 0.5)
got = published[-1].header.stamp.to_sec()
assert abs(got - (416.8 + 0.01)) < 1e-6, got
assert len([t for t in log if "clock is 315.0 s behind mine" in t]) == 1, log
# a common clock: stamps kept (to the shortest delay), no warning
published.clear(); log.clear()
n.mates = {"robot_1": Mate()}
for k in range(10):
    now[0] = 50.0 + 0.2 * k + 0.003
    n._on_tcp_pose("robot_1", 50.0 + 0.2 * k, 1.0, 2.0, 0.5)
got = published[-1].header.stamp.to_sec()
assert abs(got - (51.8 + 0.003)) < 1e-6 and not log, (got, log)
# sim time before the first /clock (now 0) is no measure: the estimate is left as it was
now[0] = 0.0
n._on_tcp_pose("robot_1", 52.0, 1.0, 2.0, 0.5)
assert abs(n.mates["robot_1"].codec.clock.offset - 0.003) < 1e-9
print("ok")
'''


def test_tcp_poses_are_restamped_on_the_receivers_clock():
    from devel_space import run_with_devel
    r = run_with_devel(TCP_POSE_CHECK)
    assert r.returncode == 0 and "ok" in r.stdout, r.stdout + r.stderr


ACK_CHECK = r'''
import rospy
from mrslam.nodes import map_exchange as mx
log = []
rospy.logwarn = lambda fmt, *a: log.append(fmt % a if a else fmt)

class Mate:
    prefix = "robot_1"
    def __init__(self):
        self.codec = mx.Codec()
        self.codec.sender("robot_0")
n = mx.MapExchangeNode.__new__(mx.MapExchangeNode)
m = Mate()
n._on_ack(m, "robot_0", 0, False, sent_seq=12)     # refused before decoding (seq 0 back)
n._on_ack(m, "robot_0", 13, False, sent_seq=13)    # decoded, could not be applied
n._on_ack(m, "robot_0", 14, True, sent_seq=14)
assert len(log) == 2, log
assert "did not take seq 12 of [robot_0]'s map: it refused the packet before decoding" in log[0], log
assert "rejected seq 13 of [robot_0]'s map (it could not use it" in log[1], log
assert m.codec.acked == 1
print("ok")
'''


def test_a_refusal_before_decoding_is_told_apart():
    from devel_space import run_with_devel
    r = run_with_devel(ACK_CHECK)
    assert r.returncode == 0 and "ok" in r.stdout, r.stdout + r.stderr
