"""Exchange sessions and transport hardening (issue 4): restarts, stale and hostile input."""
import socket
import threading
import time

import numpy as np
import pytest

from mrslam import exchange, transport
from mrslam.exchange import MapReceiver, MapSender
from mrslam.mapio import Grid
from mrslam.transport import PacketClient, PacketServer, TransportError

HOST = "127.0.1.42"


def _grid(v=0, w=60):
    d = np.full((50, w), -1, np.int8)
    d[5:45, 5:w - 5] = v
    d[10, 10:20] = 100
    return Grid(d, 0.05, (1.0, -2.0, 0.0))


def test_packet_info_reports_session_and_crc():
    tx = MapSender(session=1234)
    seq, pkt = tx.next_packet(_grid(3))
    i = exchange.info(pkt)
    assert (i.kind, i.seq, i.session, i.width, i.height) == (exchange.FULL, 1, 1234, 60, 50)
    assert i.crc == exchange.map_crc(_grid(3))
    assert MapSender().session != 0


def test_restarted_sender_is_followed_not_ignored():
    """A teammate whose master restarted starts again at seq 1: its maps must still arrive."""
    rx = MapReceiver()
    old = MapSender(session=1)
    for v in range(5):
        seq, pkt = old.next_packet(_grid(v))
        grid, s, ok = rx.receive(pkt)
        assert ok and grid is not None
        old.on_ack(s, ok)
    assert rx.latest_seq == 5
    new = MapSender(session=2)
    seq, pkt = new.next_packet(_grid(42))
    assert seq == 1
    grid, s, ok = rx.receive(pkt)
    assert ok and grid is not None and np.array_equal(grid.data, _grid(42).data)
    assert rx.restarts == 1
    new.on_ack(s, ok)
    seq, pkt = new.next_packet(_grid(43))
    assert exchange.peek(pkt)[0] == exchange.DELTA
    grid, s, ok = rx.receive(pkt)
    assert ok and np.array_equal(grid.data, _grid(43).data)
    # a late packet of the old session is ignored, not followed back
    _, late = old.next_packet(_grid(7))
    assert rx.receive(late) == (None, 6, False)
    assert np.array_equal(rx.latest.data, _grid(43).data)


def test_restarted_receiver_nacks_delta_then_gets_full():
    tx = MapSender(session=9)
    rx = MapReceiver()
    for v in (1, 2):
        _, pkt = tx.next_packet(_grid(v))
        tx.on_ack(*rx.receive(pkt)[1:])
    rx = MapReceiver()                       # the teammate restarted
    _, pkt = tx.next_packet(_grid(3))
    assert exchange.peek(pkt)[0] == exchange.DELTA
    grid, s, ok = rx.receive(pkt)
    assert grid is None and not ok and "no full map" in rx.last_error
    tx.on_ack(s, ok)
    _, pkt = tx.next_packet(_grid(4))
    assert exchange.peek(pkt)[0] == exchange.FULL
    grid, s, ok = rx.receive(pkt)
    assert ok and np.array_equal(grid.data, _grid(4).data)


def test_first_packet_seen_being_a_delta_is_nacked():
    tx = MapSender(session=5)
    _, p1 = tx.next_packet(_grid(1))
    tx.on_ack(1, True)
    _, p2 = tx.next_packet(_grid(2))
    rx = MapReceiver()
    assert rx.receive(p2)[2] is False
    assert rx.receive(p1)[2] is True


@pytest.mark.parametrize("seed", range(4))
def test_random_restarts_of_both_sides_keep_reconstruction_exact(seed):
    rng = np.random.default_rng(seed)
    tx, rx = MapSender(), MapReceiver()
    grid = _grid(0)
    delivered = 0
    for step in range(200):
        d = grid.data.copy()
        r, c = rng.integers(0, 45), rng.integers(0, 55)
        d[r:r + 4, c:c + 4] = rng.choice(np.array([-1, 0, 100], np.int8), size=(4, 4))
        grid = Grid(d, grid.resolution, grid.origin)
        u = rng.random()
        if u < 0.03:
            tx = MapSender()
        elif u < 0.06:
            rx = MapReceiver()
        seq, pkt = tx.next_packet(grid)
        if rng.random() < 0.15:
            continue                           # lost
        got, s, ok = rx.receive(pkt)
        if got is not None:
            delivered += 1
            np.testing.assert_array_equal(got.data, grid.data)
        if rng.random() < 0.9:
            tx.on_ack(s, ok)
    assert delivered > 100


def test_receiver_never_raises_on_mutated_packets():
    tx = MapSender(session=77)
    _, pkt = tx.next_packet(_grid(5))
    rng = np.random.default_rng(0)
    for _ in range(400):
        b = bytearray(pkt)
        for _ in range(int(rng.integers(1, 6))):
            b[int(rng.integers(0, len(b)))] = int(rng.integers(0, 256))
        if rng.random() < 0.3:
            b = b[:int(rng.integers(0, len(b)))]
        rx = MapReceiver()
        grid, seq, ok = rx.receive(bytes(b))
        if grid is not None:                  # only an intact map may come out
            np.testing.assert_array_equal(grid.data, _grid(5).data)
        else:
            assert not ok and rx.last_error


def test_server_limits_concurrent_transfers_and_survives():
    srv = PacketServer(HOST, 0, lambda s, p: (1, True), timeout=1.5, max_connections=2).start()
    try:
        hogs = [socket.create_connection(srv.address, timeout=2) for _ in range(4)]
        for h in hogs:
            h.sendall(b"MRST")        # never finish: each holds a slot until the server timeout
        time.sleep(0.3)
        assert srv.refused >= 1
        for h in hogs:
            h.close()
        t0 = time.monotonic()
        while True:                   # slots free again after the server-side timeout
            try:
                assert PacketClient(HOST, srv.address[1], "robot_0", timeout=1.0).send_map(b"x") == (1, True)
                break
            except (TransportError, AssertionError):
                assert time.monotonic() - t0 < 5.0
                time.sleep(0.2)
    finally:
        srv.close()


def test_client_binds_source_address():
    seen = []

    def on_map(sender, pkt):
        return 3, True
    srv = PacketServer(HOST, 0, on_map, timeout=1.0).start()
    orig = srv._handle

    def spy(sock, peer):
        seen.append(peer[0])
        orig(sock, peer)
    srv._handle = spy
    try:
        cli = PacketClient(HOST, srv.address[1], "robot_0", timeout=1.0, source_ip="127.0.1.43")
        assert cli.send_map(b"p") == (3, True)
        assert seen == ["127.0.1.43"]
    finally:
        srv.close()


def test_teammate_vanishing_mid_transfer_then_returning():
    """The peer dies while reading our map; later a new server on the same port answers."""
    lst = socket.socket()
    lst.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    lst.bind((HOST, 0))
    port = lst.getsockname()[1]
    lst.listen(1)

    def die():
        c, _ = lst.accept()
        c.recv(1000)
        c.close()
        lst.close()
    th = threading.Thread(target=die, daemon=True)
    th.start()
    tx, rx = MapSender(), MapReceiver()
    clock = [0.0]
    cli = PacketClient(HOST, port, "robot_0", timeout=1.0, backoff_initial=0.2, clock=lambda: clock[0])
    _, pkt = tx.next_packet(Grid(np.random.default_rng(1).integers(-1, 101, (300, 300)).astype(np.int8),
                                 0.05))
    t0 = time.monotonic()
    with pytest.raises(TransportError):
        cli.send_map(pkt)
    assert time.monotonic() - t0 < 3.0
    th.join(2)

    def on_map(sender, p):
        _, s, ok = rx.receive(p)
        return s, ok
    srv = PacketServer(HOST, port, on_map, timeout=2.0).start()
    try:
        clock[0] = 100.0
        seq, pkt = tx.next_packet(_grid(8))
        assert cli.send_map(pkt) == (seq, True)
        np.testing.assert_array_equal(rx.latest.data, _grid(8).data)
    finally:
        srv.close()


def test_transport_frame_with_wrong_magic_or_kind_is_refused(tmp_path):
    srv = PacketServer(HOST, 0, lambda s, p: (1, True), timeout=1.0).start()
    try:
        for raw in (transport.FRAME.pack(b"MRST", 9, 0, 0), transport.FRAME.pack(b"XXXX", 1, 0, 0)):
            with socket.create_connection(srv.address, timeout=1) as s:
                s.sendall(raw)
                s.settimeout(2)
                assert s.recv(100) == b""
    finally:
        srv.close()


def test_schedule_follows_a_clock_that_jumps_back():
    s = exchange.ExchangeSchedule(timeout=30)
    s.mark("robot_1", 100.0)
    assert not s.due("robot_1", 1, 110.0)
    assert s.due("robot_1", 1, 5.0)          # bag looped / simulator restarted
    s.mark("robot_1", 5.0)
    assert not s.due("robot_1", 1, 20.0)
    assert s.due("robot_1", 1, 35.0)
