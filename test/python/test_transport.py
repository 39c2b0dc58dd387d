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
