"""Delta map exchange: bit-identical reconstruction under loss, duplication, reordering."""
import random
import struct

import numpy as np
import pytest

from mrslam import exchange
from mrslam.exchange import MapReceiver, MapSender, PacketError
from mrslam.mapio import Grid


def _evolve(grid, rng):
    """A SLAM-like update: a patch of cells changes, sometimes the map grows."""
    d = grid.data.copy()
    origin = grid.origin
    if rng.random() < 0.15:  # grow by whole cells on some side
        l, b, r, t = (int(rng.integers(0, 6)) for _ in range(4))
        d = np.pad(d, ((b, t), (l, r)), constant_values=-1)
        origin = (origin[0] - l * grid.resolution, origin[1] - b * grid.resolution, origin[2])
    h, w = d.shape
    r0, c0 = rng.integers(0, h - 5), rng.integers(0, w - 5)
    d[r0:r0 + 5, c0:c0 + 5] = rng.choice(np.array([-1, 0, 100, 37], np.int8), size=(5, 5))
    return Grid(d, grid.resolution, origin)


def _start():
    """A map with scattered structure, so a full map does not compress to nothing."""
    rng = np.random.default_rng(99)
    data = np.full((120, 90), -1, np.int8)
    data[10:100, 10:80] = 0
    data[rng.random((120, 90)) < 0.08] = 100
    return Grid(data, 0.05, (-2.0, -3.0, 0.0))


def test_full_then_delta_round_trip_is_bit_identical():
    rng = np.random.default_rng(1)
    a = _start()
    b = _evolve(_evolve(a, rng), rng)
    p_full = exchange.encode(a, 1)
    assert exchange.peek(p_full)[0] == exchange.FULL
    ra = exchange.decode(p_full)
    np.testing.assert_array_equal(ra.data, a.data)
    p_delta = exchange.encode(b, 2, a, 1)
    assert exchange.peek(p_delta)[0] == exchange.DELTA
    rb = exchange.decode(p_delta, ra)
    np.testing.assert_array_equal(rb.data, b.data)
    assert rb.origin == b.origin and rb.resolution == b.resolution
    assert len(p_delta) < len(p_full) / 5


def test_delta_against_wrong_base_is_rejected():
    rng = np.random.default_rng(2)
    a = _start()
    b = _evolve(a, rng)
    c = _evolve(b, rng)
    with pytest.raises(PacketError, match="checksum"):
        exchange.decode(exchange.encode(c, 3, b, 2), a)
    with pytest.raises(PacketError, match="needs base"):
        exchange.decode(exchange.encode(c, 3, b, 2), None)


def test_resolution_change_forces_full_map():
    a = _start()
    b = Grid(np.zeros((10, 10), np.int8), 0.1, (0, 0, 0))
    assert exchange.peek(exchange.encode(b, 2, a, 1))[0] == exchange.FULL


@pytest.mark.parametrize("seed", range(6))
def test_long_random_sequences_with_drops_duplicates_reordering(seed):
    rng = np.random.default_rng(seed)
    prng = random.Random(seed)
    sender, receiver = MapSender(), MapReceiver()
    grid = _start()
    truth = {}
    in_flight = []     # packets the network holds (reordering)
    acks = []
    full = delta = 0
    for step in range(300):
        grid = _evolve(grid, rng)
        seq, pkt = sender.next_packet(grid)
        truth[seq] = grid
        if exchange.peek(pkt)[0] == exchange.FULL:
            full += 1
        else:
            delta += 1
        if prng.random() > 0.2:                 # 20 % lost
            in_flight.append(pkt)
            if prng.random() < 0.1:             # 10 % duplicated
                in_flight.append(pkt)
        prng.shuffle(in_flight) if prng.random() < 0.2 else None
        deliver = in_flight[:prng.randint(0, len(in_flight))] if prng.random() < 0.3 else in_flight
        in_flight = in_flight[len(deliver):]
        for p in deliver:
            if prng.random() < 0.05:            # corrupted in transit
                p = p[:-3] + bytes(3)
            got, s, ok = receiver.receive(p)
            if got is not None:
                np.testing.assert_array_equal(got.data, truth[s].data)
                assert got.origin == truth[s].origin
            acks.append((s, ok))
        for s, ok in acks:
            if prng.random() > 0.2:             # acks get lost too
                sender.on_ack(s, ok)
        acks = []
    # a clean final round always converges
    seq, pkt = sender.next_packet(grid)
    got, s, ok = receiver.receive(pkt)
    if not ok:
        sender.on_ack(s, False)
        seq, pkt = sender.next_packet(grid)
        got, s, ok = receiver.receive(pkt)
    assert ok and np.array_equal(receiver.latest.data, grid.data)
    assert delta > full


def test_garbage_and_absurd_packets_are_rejected_not_raised():
    r = MapReceiver()
    for bad in (b"", b"MRSX", bytes(200), b"x" * 1000):
        assert r.receive(bad) == (None, 0, False)
    a = _start()
    pkt = bytearray(exchange.encode(a, 1))
    exchange.HEADER.pack_into(pkt, 0, b"MRSX", exchange.VERSION, 0, 0, 1, 0, 100000, 100000, 0.05,
                              0, 0, 0, 0, 0, 0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0)
    with pytest.raises(PacketError, match="absurd"):
        exchange.decode(bytes(pkt))
    for stamp, pose in ((float("nan"), (0, 0, 0)), (1.0, (0, float("inf"), 0))):
        pkt = exchange.encode(a, 1, source="robot_1", pose=pose, stamp=stamp)
        with pytest.raises(PacketError, match="non-finite"):
            exchange.info(pkt)
        assert r.receive(pkt) == (None, 0, False)
    for stamp in (-1.0, 5e9):                   # finite, but no ROS time: refused, not stored
        pkt = exchange.encode(a, 1, source="robot_1", stamp=stamp)
        with pytest.raises(PacketError, match="not a ROS time"):
            exchange.info(pkt)
        assert r.receive(pkt) == (None, 0, False)
    bad = bytearray(exchange.encode(a, 1, source="robot_1"))
    bad[exchange.HEADER.size:exchange.HEADER.size + 2] = b"\xff\xfe"
    assert r.receive(bytes(bad)) == (None, 0, False)
    assert "UTF-8" in r.last_error
    bad = bytearray(exchange.encode(a, 1, source="robot_1"))
    bad[exchange.HEADER.size - 2] = 200         # a prefix length past the limit
    assert r.receive(bytes(bad)) == (None, 0, False)
    assert "prefix lengths" in r.last_error
    v1 = bytearray(exchange.encode(a, 1))
    v1[4] = 1                                   # a packet of the earlier format: refused by name
    with pytest.raises(PacketError, match="not an mrslam map packet"):
        exchange.info(bytes(v1))


def test_epochs_resolutions_and_cell_values_no_map_message_can_carry_are_refused():
    r = MapReceiver()
    a = _start()
    for epoch, frame_epoch in ((1e15, 0.0), (0.0, 1e15), (-1.0, 0.0)):
        pkt = exchange.encode(a, 1, source="robot_1", epoch=epoch, frame_epoch=frame_epoch)
        with pytest.raises(PacketError, match="epoch"):
            exchange.info(pkt)
        assert r.receive(pkt) == (None, 0, False)     # a corrupt epoch would outrank every real one
    assert exchange.info(exchange.encode(a, 1, epoch=1.8e9, frame_epoch=1.8e9)).epoch == 1.8e9
    tiny = Grid(a.data, 1e-300, a.origin)
    with pytest.raises(PacketError, match="does not fit nav_msgs/MapMetaData.s float32"):
        exchange.decode(exchange.encode(tiny, 1))
    wild = Grid(a.data.copy(), a.resolution, a.origin)
    wild.data[0, 0], wild.data[1, 1] = 127, -100
    with pytest.raises(PacketError, match="cell values must be -1"):
        exchange.decode(exchange.encode(wild, 1))
    got, _, ok = r.receive(exchange.encode(wild, 1, source="robot_1"))
    assert got is None and not ok and "cell values" in r.last_error
    assert np.array_equal(exchange.decode(exchange.encode(a, 2)).data, a.data)
    # a delta on the wrong base is reported as that (the checksum comes first), not as bad values
    other = Grid(np.full_like(a.data, 100), a.resolution, a.origin)
    with pytest.raises(PacketError, match="checksum mismatch"):
        exchange.decode(exchange.encode(a, 3, base=a, base_seq=2), base=other)


def test_streams_carry_their_source_pose_and_stamp():
    """A relayed map keeps whose map it is, where the sender placed it and when it was made."""
    a = _start()
    sender = MapSender()
    seq, pkt = sender.next_packet(a, source="robot_2", pose=(1.5, -2.0, 0.25), stamp=123.5,
                                  origin="robot_3", epoch=1797950000.25, frame_epoch=1797950001.5)
    h = exchange.info(pkt)
    assert (h.source, h.pose, h.stamp, h.seq, h.kind, h.origin, h.epoch, h.frame_epoch) == (
        "robot_2", (1.5, -2.0, 0.25), 123.5, 1, exchange.FULL, "robot_3", 1797950000.25, 1797950001.5)
    r = MapReceiver()
    got, s, ok = r.receive(pkt)
    assert ok and np.array_equal(got.data, a.data)
    sender.on_ack(s, ok)
    # a delta whose cells did not change still carries a new placement
    seq, pkt = sender.next_packet(a, source="robot_2", pose=(1.6, -2.0, 0.26), stamp=130.0)
    h = exchange.info(pkt)
    assert h.kind == exchange.DELTA and h.pose == (1.6, -2.0, 0.26) and h.stamp == 130.0
    assert len(pkt) < 200
    got, s, ok = r.receive(pkt)
    assert ok and np.array_equal(got.data, a.data)
    assert exchange.info(exchange.encode(a, 1)).source == ""
    with pytest.raises(ValueError, match="longer than"):
        exchange.encode(a, 1, source="r" * 33)


def test_schedule_needs_good_link_and_timeout():
    s = exchange.ExchangeSchedule(timeout=30)
    assert not s.due("robot_1", 0, 0.0)
    assert s.due("robot_1", 1, 0.0)
    s.mark("robot_1", 0.0)
    assert not s.due("robot_1", 1, 29.9)
    assert s.due("robot_1", 1, 30.0)
    assert not s.due("robot_1", 0, 100.0)
    s.forget("robot_1")
    assert s.due("robot_1", 1, 1.0)
    with pytest.raises(ValueError):
        exchange.ExchangeSchedule(-1)


def test_a_placement_packet_carries_the_placement_and_no_map():
    pkt = exchange.encode_placement(3, "robot_2", (1.5, -2.0, 0.25), 42.5, "robot_1", 1.7e9, 1.6e9,
                                    session=77)
    h = exchange.info(pkt)
    assert h.kind == exchange.PLACEMENT and (h.width, h.height) == (0, 0)
    assert (h.seq, h.session, h.source, h.origin) == (3, 77, "robot_2", "robot_1")
    assert h.pose == (1.5, -2.0, 0.25) and (h.stamp, h.epoch, h.frame_epoch) == (42.5, 1.7e9, 1.6e9)
    assert len(pkt) < 200
    with pytest.raises(exchange.PacketError, match="carries no map"):
        exchange.decode(pkt)
    grid, seq, ok = exchange.MapReceiver().receive(pkt)    # a map stream never takes it
    assert grid is None and not ok
    with pytest.raises(exchange.PacketError, match="carries a map or a payload"):
        exchange.info(pkt + b"x")
    bad = bytearray(pkt)
    struct.pack_into("<I", bad, 16, 5)                     # width 5
    with pytest.raises(exchange.PacketError, match="carries a map"):
        exchange.info(bytes(bad))
    nan = exchange.encode_placement(4, "robot_2", (float("nan"), 0.0, 0.0), 1.0, "robot_1", 1.0, 1.0)
    with pytest.raises(exchange.PacketError, match="non-finite"):
        exchange.info(nan)
