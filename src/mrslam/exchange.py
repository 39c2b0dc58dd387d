"""Map exchange encoding: compressed full maps, then deltas against the last ack.

ROS-free core of the seed's section 3.4 and its future work (send only what
changed). A sender keeps, per teammate and stream, the maps it sent by sequence number
and the newest one the teammate acknowledged; the next packet is a *delta*
against that acknowledged map, or a *full* map when there is none (first
contact, or after a loss, a duplicate, a reordering or a NACK made the
receiver's copy uncertain). The receiver rebuilds the map, checks a CRC-32 of
the result (cells, size, resolution, origin) and acknowledges: its
reconstruction is bit-identical to the sender's map, or it is rejected and the
sender falls back to a full map.

Packet layout (little endian), ``HEADER``, the two prefixes, then a zlib stream::

    magic b"MRSX", version u8, kind u8 (0 full, 1 delta, 2 placement), session u16,
    seq u32, base_seq u32, width u32, height u32, resolution f64,
    origin x f64, y f64, yaw f64, crc32 u32 of the resulting map,
    col_off i32, row_off i32 (delta: where the base map sits in the new one),
    stamp f64 (when the map's owner made it, [s]),
    pose x f64, y f64, theta f64 (the map frame's pose in the sender's map frame),
    epoch f64 (when the map's owner began this map frame: a robot that restarts
    starts a new frame, and maps or placements of two epochs are never combined),
    frame epoch f64 (the sender's own epoch: the frame the pose is in),
    source length u8, origin length u8, then the two prefixes (UTF-8, at most 32
    bytes each): whose partial map it is, and the robot whose own alignment the
    placement rests on

A *placement* packet (kind 2) carries no map: width and height 0, resolution 1, no
zlib stream. It tells the receiver where the sender's own alignment (or the known start
poses) placed the receiver's map frame in the sender's: source = the receiver, pose = that
placement, stamp = the stamp of the receiver's map it was made on, origin = the sender,
epoch = the receiver's epoch it was made in, frame epoch = the sender's own. The receiver
may use the inverse to place the sender when its own alignment of the sender's map finds
nothing (after checking it on its own maps: :func:`mrslam.align.check_placement`); it is
sent with every exchange, right after the own map, and its acknowledgement is ignored.

Streams: a robot sends its own partial map (source = itself, pose the identity)
and relays the partial maps of robots it has placed, each as a stream of its
own (source = that robot, pose = where the sender placed its map frame). A
stream is one :class:`MapSender` / :class:`MapReceiver` pair, so each has its
own sequence numbers, sessions and acknowledgements. Because every map keeps
its owner, a receiver never aligns a map holding its own walls (placed by the
sender's estimate) and never merges a robot's cells twice. A relayed placement
also names its origin, the robot that aligned the map itself (or knew it from
start poses) at the root of the chain of relays: a robot never takes a
placement that rests on its own estimate back from a teammate, so relays cannot
go round in a loop.

A delta payload is the cell-wise difference ``new - base`` (int8, wrapping),
with the base embedded at (col_off, row_off) in the new extent and unknown
(-1) elsewhere: it is zero wherever nothing changed, so it compresses to
almost nothing. Maps that grow keep their cells; a resolution change or a
shift that is not a whole number of cells forces a full map.

Sessions: every :class:`MapSender` draws a random non-zero 16-bit session id
and stamps it on its packets. Sequence numbers only order packets of one
session, so a teammate that restarts (its master and nodes killed and started
again, its sequence back at 1) is recognised: the receiver drops what it
rebuilt from the old session as soon as a full map of the new session arrives,
and rejects deltas of a session it has no full map of (the sender then falls
back to a full map). Late packets of a session the receiver already left are
ignored.
"""

import random
import struct
import zlib
from collections import OrderedDict, namedtuple

import numpy as np

from .mapio import Grid, MapFormatError, check_cell_values, check_resolution
from .relay import MapStart

MAGIC = b"MRSX"
VERSION = 2
FULL, DELTA, PLACEMENT = 0, 1, 2
HEADER = struct.Struct("<4sBBHIIIIddddIiiddddddBB")
SOURCE_MAX = 32                 # bytes of a source prefix (UTF-8)
MAX_CELLS = 50_000_000          # refuse absurd sizes (a 7000 x 7000 map)


class PacketError(ValueError):
    """A packet that cannot be decoded: malformed, corrupt, or its base is unknown."""


def map_crc(grid):
    """CRC-32 over the cells, size, resolution and origin of a grid."""
    meta = struct.pack("<IIdddd", grid.width, grid.height, grid.resolution, *grid.origin)
    return zlib.crc32(np.ascontiguousarray(grid.data, dtype=np.int8).tobytes(), zlib.crc32(meta))


def _embed_offset(base, new):
    """(col_off, row_off) of base's cell (0,0) in new's grid, or None if not cell-aligned."""
    if base.resolution != new.resolution or base.origin[2] != new.origin[2]:
        return None
    col = (base.origin[0] - new.origin[0]) / new.resolution
    row = (base.origin[1] - new.origin[1]) / new.resolution
    ci, ri = int(round(col)), int(round(row))
    if abs(col - ci) > 1e-6 or abs(row - ri) > 1e-6:
        return None
    return ci, ri


def _embedded(base, shape, off):
    """base's cells placed at off in an unknown array of the given shape."""
    out = np.full(shape, -1, dtype=np.int8)
    c0, r0 = off
    h, w = base.data.shape
    rs, cs = max(0, r0), max(0, c0)
    re_, ce = min(shape[0], r0 + h), min(shape[1], c0 + w)
    if rs < re_ and cs < ce:
        out[rs:re_, cs:ce] = base.data[rs - r0:re_ - r0, cs - c0:ce - c0]
    return out


PacketInfo = namedtuple("PacketInfo",
                        "kind seq base_seq session width height crc source pose stamp origin epoch "
                        "frame_epoch")
MAX_STAMP = 4294967295.0        # a ROS time's seconds are uint32


def _source_bytes(source):
    raw = (source or "").encode("utf-8")
    if len(raw) > SOURCE_MAX:
        raise ValueError("source prefix %r is longer than %d bytes" % (source, SOURCE_MAX))
    return raw


def encode(grid, seq, base=None, base_seq=0, level=9, session=0, source="", pose=(0.0, 0.0, 0.0),
           stamp=0.0, origin="", epoch=0.0, frame_epoch=0.0):
    """One packet carrying `grid`: a delta against `base` when possible, else full.

    ``source``, ``pose``, ``stamp``, ``origin``, ``epoch`` and ``frame_epoch`` travel in the
    header (module docstring).
    """
    src, org = _source_bytes(source), _source_bytes(origin)
    off = _embed_offset(base, grid) if base is not None else None
    data = np.ascontiguousarray(grid.data, dtype=np.int8)
    if off is None:
        kind, payload, off, base_seq = FULL, data.tobytes(), (0, 0), 0
    else:
        diff = (data.astype(np.int16) - _embedded(base, data.shape, off)).astype(np.int8)
        kind, payload = DELTA, diff.tobytes()
    header = HEADER.pack(MAGIC, VERSION, kind, session & 0xFFFF, seq, base_seq, grid.width, grid.height,
                         grid.resolution, *grid.origin, map_crc(grid), off[0], off[1],
                         float(stamp), float(pose[0]), float(pose[1]), float(pose[2]), float(epoch),
                         float(frame_epoch), len(src), len(org))
    return header + src + org + zlib.compress(payload, level)


def encode_placement(seq, source, pose, stamp, origin, epoch, frame_epoch, session=0):
    """A placement packet (module docstring): `source`'s map frame at `pose` in the sender's
    (`origin`'s) map frame, made on `source`'s map of `stamp` [s] and `epoch`; `frame_epoch`
    is the sender's own epoch."""
    src, org = _source_bytes(source), _source_bytes(origin)
    return HEADER.pack(MAGIC, VERSION, PLACEMENT, session & 0xFFFF, seq, 0, 0, 0, 1.0, 0.0, 0.0, 0.0, 0,
                       0, 0, float(stamp), float(pose[0]), float(pose[1]), float(pose[2]),
                       float(epoch), float(frame_epoch), len(src), len(org)) + src + org


def peek(packet):
    """(kind, seq, base_seq) of a packet without decoding it."""
    h = _header(packet)[0]
    return h[2], h[4], h[5]


def info(packet):
    """PacketInfo (kind, seq, base_seq, session, width, height, crc, source, pose, stamp, origin,
    epoch)."""
    h = _header(packet)[0]
    return PacketInfo(h[2], h[4], h[5], h[3], h[6], h[7], h[12], h[21], (h[16], h[17], h[18]), h[15],
                      h[22], h[19], h[20])


def _header(packet):
    """(header fields with source and origin decoded, offset of the zlib stream)."""
    if not isinstance(packet, (bytes, bytearray, memoryview)) or len(packet) < HEADER.size:
        raise PacketError("packet too short (%d bytes)" % (len(packet) if packet is not None else 0))
    h = HEADER.unpack_from(packet)
    if h[0] != MAGIC or h[1] != VERSION or h[2] not in (FULL, DELTA, PLACEMENT):
        raise PacketError("not an mrslam map packet (magic/version/kind %r %r %r)" % h[:3])
    width, height = h[6], h[7]
    if h[2] == PLACEMENT:
        if width or height or len(packet) != HEADER.size + h[21] + h[22]:
            raise PacketError("placement packet %d carries a map or a payload" % h[4])
    elif width == 0 or height == 0 or width * height > MAX_CELLS:
        raise PacketError("absurd map size %d x %d" % (width, height))
    ls, lo = h[21], h[22]
    end = HEADER.size + ls + lo
    if ls > SOURCE_MAX or lo > SOURCE_MAX or len(packet) < end:
        raise PacketError("packet %d: bad source/origin prefix lengths %d, %d" % (h[4], ls, lo))
    try:
        raw = bytes(packet[HEADER.size:end])
        source, origin = raw[:ls].decode("utf-8"), raw[ls:].decode("utf-8")
    except UnicodeDecodeError as e:
        raise PacketError("packet %d: source or origin prefix is not UTF-8" % h[4]) from e
    if not all(np.isfinite(h[15:21])):
        raise PacketError("packet %d: non-finite stamp, pose or epoch %r" % (h[4], h[15:21]))
    if not 0.0 <= h[15] <= MAX_STAMP:
        raise PacketError("packet %d: stamp %r s is not a ROS time" % (h[4], h[15]))
    if not all(MapStart.valid_epoch(e, zero_ok=True) for e in h[19:21]):
        # epochs are wall-clock seconds (0: none); a huge one would outrank every real map frame
        raise PacketError("packet %d: epoch %r / frame epoch %r outside 0..%g s" % (h[4], h[19], h[20],
                                                                                   MapStart.EPOCH_MAX))
    try:        # nav_msgs/MapMetaData's resolution is a float32: it must not arrive as 0 or inf
        check_resolution(h[8], "packet %d: resolution" % h[4])
    except MapFormatError as e:
        raise PacketError(str(e)) from e
    return h[:21] + (source, origin), end


def decode(packet, base=None):
    """Rebuild the map of a packet (a delta needs its base map). Raises PacketError."""
    h, start = _header(packet)
    _, _, kind, _, seq, base_seq, width, height, res, ox, oy, oyaw, crc, c0, r0 = h[:15]
    if kind == PLACEMENT:
        raise PacketError("packet %d is a placement: it carries no map" % seq)
    n = width * height
    try:
        d = zlib.decompressobj()
        raw = d.decompress(bytes(packet[start:]), n + 1)
    except zlib.error as e:
        raise PacketError("corrupt payload in packet %d: %s" % (seq, e)) from e
    if len(raw) != n or not d.eof:
        raise PacketError("payload of packet %d has the wrong size" % seq)
    cells = np.frombuffer(raw, dtype=np.int8).reshape(height, width)
    if kind == DELTA:
        if base is None:
            raise PacketError("delta %d needs base map %d, which is not here" % (seq, base_seq))
        cells = (cells.astype(np.int16) + _embedded(base, (height, width), (c0, r0))).astype(np.int8)
    try:
        grid = Grid(cells.copy(), res, (ox, oy, oyaw))
    except ValueError as e:
        raise PacketError("packet %d: %s" % (seq, e)) from e
    if map_crc(grid) != crc:
        raise PacketError("packet %d: map checksum mismatch (base %d differs from the sender's)"
                          % (seq, base_seq))
    try:        # after the checksum: a delta on a wrong base is that, not bad values
        check_cell_values(grid.data, "map")
    except ValueError as e:
        raise PacketError("packet %d: %s" % (seq, e)) from e
    return grid


class MapSender:
    """Sender side for one teammate: chooses full or delta, tracks acknowledgements."""

    def __init__(self, keep=8, session=None):
        self.seq = 0
        self.sent = OrderedDict()     # seq -> Grid sent (recent only)
        self.acked_seq = None         # newest seq the teammate acknowledged
        self.keep = keep
        self.session = session if session is not None else random.SystemRandom().randint(1, 0xFFFF)

    def next_packet(self, grid, source="", pose=(0.0, 0.0, 0.0), stamp=0.0, origin="", epoch=0.0,
                    frame_epoch=0.0):
        """Encode the current map for this teammate; returns (seq, packet bytes)."""
        self.seq += 1
        base = self.sent.get(self.acked_seq) if self.acked_seq is not None else None
        packet = encode(grid, self.seq, base, self.acked_seq or 0, session=self.session,
                        source=source, pose=pose, stamp=stamp, origin=origin, epoch=epoch,
                        frame_epoch=frame_epoch)
        self.sent[self.seq] = grid.copy()
        while len(self.sent) > self.keep:
            self.sent.popitem(last=False)
        return self.seq, packet

    def on_ack(self, seq, ok=True):
        """The teammate acknowledged (ok) or rejected (not ok) packet `seq`."""
        if not ok:
            self.acked_seq = None     # next packet is a full map
        elif seq in self.sent and (self.acked_seq is None or seq > self.acked_seq):
            self.acked_seq = seq

    def reset(self):
        """Forget the teammate's state (e.g. it restarted): next packet is full."""
        self.acked_seq = None


class MapReceiver:
    """Receiver side for one sender: rebuilds maps, says what to acknowledge.

    ``last_error`` holds the reason of the last rejected packet (for logs).
    """

    def __init__(self, keep=8, retired_keep=16):
        self.maps = OrderedDict()     # seq -> Grid rebuilt (current session)
        self.latest_seq = 0
        self.session = None           # session of the sender we follow
        self.retired = OrderedDict()  # sessions we left (their late packets are ignored)
        self.keep, self.retired_keep = keep, retired_keep
        self.last_error = ""
        self.restarts = 0             # times the sender was seen starting a new session

    def receive(self, packet):
        """Returns (grid or None, seq, ok): grid is new, None for a duplicate/old packet.

        ``ok`` False means the packet was rejected (send a NACK: the sender
        falls back to a full map). Never raises for bad packets.
        """
        try:
            h = info(packet)
        except PacketError as e:
            self.last_error = str(e)
            return None, 0, False
        kind, seq = h.kind, h.seq
        if h.session != self.session:
            if h.session in self.retired:
                self.last_error = "packet %d belongs to an old session of the sender" % seq
                return None, seq, False
            if kind == DELTA:
                self.last_error = ("delta %d of a sender session (%d) this receiver has no full "
                                   "map of" % (seq, h.session))
                return None, seq, False
            try:
                grid = decode(packet)
            except PacketError as e:
                self.last_error = str(e)
                return None, seq, False
            if self.session is not None:
                self.retired[self.session] = True
                while len(self.retired) > self.retired_keep:
                    self.retired.popitem(last=False)
                self.restarts += 1
            self.session = h.session
            self.maps.clear()
            self._store(seq, grid)
            return grid, seq, True
        if seq <= self.latest_seq:
            return None, seq, seq in self.maps      # duplicate or late: nothing new
        try:
            grid = decode(packet, self.maps.get(h.base_seq) if kind == DELTA else None)
        except PacketError as e:
            self.last_error = str(e)
            return None, seq, False
        self._store(seq, grid)
        return grid, seq, True

    def _store(self, seq, grid):
        self.maps[seq] = grid
        self.latest_seq = seq
        while len(self.maps) > self.keep:
            self.maps.popitem(last=False)

    @property
    def latest(self):
        return self.maps.get(self.latest_seq)


class ExchangeSchedule:
    """When to send a map to each teammate (seed section 3.4).

    A map goes to teammate j only while j's link state is 1 (good) and at
    least ``timeout`` seconds have passed since the last exchange with j.
    """

    def __init__(self, timeout=30.0):
        if timeout < 0:
            raise ValueError("exchange timeout must be >= 0 s, got %r" % timeout)
        self.timeout = float(timeout)
        self.last = {}                # prefix -> time of the last exchange [s]

    def due(self, prefix, state, now):
        if state != 1:
            return False
        last = self.last.get(prefix)
        # a clock that jumped back (bag played in a loop, simulator restarted) would otherwise
        # hold the exchange until it reached the old time again
        return last is None or now - last >= self.timeout or now < last

    def mark(self, prefix, now):
        self.last[prefix] = now

    def forget(self, prefix):
        self.last.pop(prefix, None)
