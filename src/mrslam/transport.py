"""Robot-to-robot transport for the multi-master deployment (one roscore per robot).

ROS-free. It plays the role of wifi_comm's foreign relays in the seed: each
robot's exchange node listens on its own IP from the robot table, and sends
to a teammate by that teammate's IP. Every transfer is one short TCP
connection carrying one framed request and one framed reply, so a teammate
whose master (and nodes) vanish mid-transfer costs one timeout, and the next
transfer after it returns simply connects again; there is no session state
to repair.

Frame: ``b"MRST"``, kind u8, sender length u8, payload length u32, then the
sender's prefix (ASCII) and the payload. Kinds: MAP (payload = an
:mod:`mrslam.exchange` packet; the reply is ACK with ``seq u32, ok u8``) and
POSE (payload = ``stamp, x, y, yaw`` as 4 f64; the reply is ACK with seq 0).
Frames above ``max_payload`` are refused without reading them.
"""

import logging
import socket
import socketserver
import struct
import threading
import time

log = logging.getLogger("rosout")

MAGIC = b"MRST"
MAP, POSE, ACK = 1, 2, 3
FRAME = struct.Struct("<4sBBI")
ACK_BODY = struct.Struct("<IB")
POSE_BODY = struct.Struct("<dddd")
DEFAULT_MAX_PAYLOAD = 64 * 1024 * 1024


class TransportError(OSError):
    """A transfer failed: teammate unreachable, timed out, or replied garbage."""


def _recv_exact(sock, n, deadline):
    buf = bytearray()
    while len(buf) < n:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            raise TransportError("timed out after %d of %d bytes" % (len(buf), n))
        sock.settimeout(remaining)
        try:
            chunk = sock.recv(min(1 << 20, n - len(buf)))
        except socket.timeout as e:
            raise TransportError("timed out after %d of %d bytes" % (len(buf), n)) from e
        if not chunk:
            raise TransportError("connection closed after %d of %d bytes" % (len(buf), n))
        buf += chunk
    return bytes(buf)


def pack_frame(kind, sender, payload):
    s = sender.encode("ascii")
    if len(s) > 255:
        raise ValueError("sender name too long")
    return FRAME.pack(MAGIC, kind, len(s), len(payload)) + s + payload


def read_frame(sock, deadline, max_payload=DEFAULT_MAX_PAYLOAD):
    """(kind, sender, payload) of the next frame; raises TransportError."""
    magic, kind, slen, plen = FRAME.unpack(_recv_exact(sock, FRAME.size, deadline))
    if magic != MAGIC or kind not in (MAP, POSE, ACK):
        raise TransportError("not an mrslam transport frame")
    if plen > max_payload:
        raise TransportError("frame of %d bytes exceeds the %d byte limit" % (plen, max_payload))
    sender = _recv_exact(sock, slen, deadline).decode("ascii", "replace")
    return kind, sender, _recv_exact(sock, plen, deadline)


class PacketServer:
    """Listens on (host, port); calls handlers for MAP and POSE frames from teammates.

    ``on_map(sender, packet) -> (seq, ok)`` and ``on_pose(sender, stamp, x, y, yaw)``
    run on the server's threads. A handler that raises is logged and answered
    with ok=False; it never stops the server.
    """

    def __init__(self, host, port, on_map, on_pose=None, timeout=5.0,
                 max_payload=DEFAULT_MAX_PAYLOAD, max_connections=16):
        outer = self

        class Handler(socketserver.BaseRequestHandler):
            def handle(self):
                if not outer._slots.acquire(blocking=False):
                    outer.refused += 1
                    log.warning("transport: %d transfers in progress, refusing one from %s",
                                max_connections, self.client_address[0])
                    return
                try:
                    outer._handle(self.request, self.client_address)
                finally:
                    outer._slots.release()

        class Server(socketserver.ThreadingTCPServer):
            allow_reuse_address = True
            daemon_threads = True

        self.on_map, self.on_pose = on_map, on_pose
        self.timeout, self.max_payload = timeout, max_payload
        self._slots = threading.BoundedSemaphore(max_connections)
        self.refused = 0
        self._server = Server((host, port), Handler)
        self.address = self._server.server_address
        self._thread = threading.Thread(target=self._server.serve_forever, daemon=True,
                                        name="mrslam-transport-%s:%d" % self.address)

    def start(self):
        self._thread.start()
        return self

    def close(self):
        self._server.shutdown()
        self._server.server_close()

    def _handle(self, sock, peer):
        deadline = time.monotonic() + self.timeout
        try:
            kind, sender, payload = read_frame(sock, deadline, self.max_payload)
        except (TransportError, OSError, struct.error) as e:
            log.warning("transport: dropped a bad transfer from %s: %s", peer[0], e)
            return
        seq, ok = 0, False
        try:
            if kind == MAP:
                seq, ok = self.on_map(sender, payload)
            elif kind == POSE and self.on_pose is not None and len(payload) == POSE_BODY.size:
                self.on_pose(sender, *POSE_BODY.unpack(payload))
                ok = True
        except Exception as e:  # a handler bug must not kill the listener
            log.error("transport: handler for %s from %s failed: %r", kind, sender, e)
        try:
            sock.settimeout(max(0.1, deadline - time.monotonic()))
            sock.sendall(pack_frame(ACK, "", ACK_BODY.pack(seq & 0xFFFFFFFF, int(bool(ok)))))
        except OSError as e:
            log.warning("transport: could not answer %s: %s", sender, e)


class PacketClient:
    """Sends frames to one teammate's PacketServer, with backoff after failures.

    Not thread-safe: use one client per sending thread (e.g. one for maps with
    a long timeout, one for poses with a short one).
    """

    def __init__(self, host, port, sender, timeout=5.0, backoff_initial=0.5, backoff_max=10.0,
                 clock=time.monotonic, source_ip=None):
        self.host, self.port, self.sender = host, port, sender
        self.source = (source_ip, 0) if source_ip else None
        self.timeout = timeout
        self.backoff_initial, self.backoff_max = backoff_initial, backoff_max
        self._backoff = 0.0
        self._next_try = 0.0
        self._clock = clock
        self.failures = 0

    def ready(self):
        """False while backing off after a failure."""
        return self._clock() >= self._next_try

    def _transfer(self, kind, payload):
        if not self.ready():
            raise TransportError("backing off %.1f s after failures" % (self._next_try - self._clock()))
        deadline = time.monotonic() + self.timeout
        try:
            with socket.create_connection((self.host, self.port), timeout=self.timeout,
                                          source_address=self.source) as sock:
                sock.settimeout(self.timeout)
                sock.sendall(pack_frame(kind, self.sender, payload))
                rkind, _, body = read_frame(sock, deadline, 64)
            if rkind != ACK or len(body) != ACK_BODY.size:
                raise TransportError("bad reply from %s:%d" % (self.host, self.port))
        except (OSError, struct.error) as e:
            self.failures += 1
            self._backoff = min(self.backoff_max, max(self.backoff_initial, 2 * self._backoff))
            self._next_try = self._clock() + self._backoff
            if isinstance(e, TransportError):
                raise
            raise TransportError("%s:%d: %s" % (self.host, self.port, e)) from e
        self._backoff = 0.0
        self._next_try = 0.0
        return ACK_BODY.unpack(body)

    def send_map(self, packet):
        """Send one exchange packet; returns (seq, ok) from the teammate's ack."""
        seq, ok = self._transfer(MAP, packet)
        return seq, bool(ok)

    def send_pose(self, stamp, x, y, yaw):
        return bool(self._transfer(POSE, POSE_BODY.pack(stamp, x, y, yaw))[1])


class ClockOffset:
    """The offset of a teammate's clock from this robot's, from the arrival of its stamped poses.

    Robots without a common clock (no NTP yet, or each playing its own bag) stamp their poses in
    their own time; a receiver that compares such a stamp with its own clock (the mutual filter's
    freshness check) would find every pose minutes old. Each arrival gives ``arrival - stamp`` =
    clock offset + transfer delay; the smallest of the last ``window`` arrivals is the offset plus
    the shortest delay seen, so a late pose keeps its age. A clock step that makes the offset
    smaller is followed at once; one that makes it larger (the receiver's clock stepping forward,
    the sender's back, a sender that rebooted) is followed once ``settle`` arrivals in a row are
    more than ``step`` seconds above the estimate. Not thread-safe: callers serialise. ROS-free.
    """

    def __init__(self, window=50, settle=5, step=1.0):
        if window < 1 or settle < 1:
            raise ValueError("ClockOffset: window and settle must be >= 1")
        self.window, self.settle, self.step = int(window), int(settle), float(step)
        self._recent = []

    def update(self, arrival, stamp):
        """Record one arrival (both in seconds); returns the current offset estimate [s]."""
        d = arrival - stamp
        self._recent.append(d)
        del self._recent[:-self.window]
        tail = self._recent[-self.settle:]
        if len(tail) == self.settle and min(tail) > min(self._recent) + self.step:
            self._recent = tail          # the clocks stepped apart: start again from these
        return self.offset

    @property
    def offset(self):
        return min(self._recent) if self._recent else 0.0

    def local(self, stamp):
        """``stamp`` of the teammate's clock on this robot's clock."""
        return stamp + self.offset
