"""Stand-in server and poller over loopback (127.0.1.7 only; ephemeral ports)."""

import socket
import threading
import time

import pytest

from mrslam.olsr import (LinkState, NeighborState, NodeState, OlsrBadReply, OlsrClient, OlsrClientError,
                         OlsrConnectError, OlsrRemoteError, OlsrReplyTooLarge, OlsrStandinServer,
                         OlsrTimeoutError, parse_txtinfo)
from mrslam.olsr.standin import txtinfo_reply

HOST = "127.0.1.7"


def state(lq=255, nlq=255):
    return NodeState(HOST, links=[LinkState("127.0.1.8", lq, nlq), LinkState("127.0.1.9", 100, 200)],
                     neighbors=[NeighborState("127.0.1.8", True, True, False, 3, ["127.0.1.9"]),
                                NeighborState("127.0.1.9", False)])


def raw_request(port, line, timeout=2.0):
    with socket.create_connection((HOST, port), timeout=timeout) as s:
        s.sendall(line)
        out = b""
        while True:
            chunk = s.recv(65536)
            if not chunk:
                return out
            out += chunk


@pytest.fixture
def server():
    box = {"state": state()}
    srv = OlsrStandinServer(HOST, 0, lambda: box["state"], request_timeout=0.3)
    srv.start()
    srv.box = box
    yield srv
    srv.stop()


class FakePeer:
    """A misbehaving 'daemon': behaviour(conn, stop_event) runs per connection."""

    def __init__(self, behaviour):
        self.behaviour = behaviour
        self.stop_ev = threading.Event()
        self.lsock = socket.socket()
        self.lsock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.lsock.bind((HOST, 0))
        self.lsock.listen(8)
        self.lsock.settimeout(0.05)
        self.port = self.lsock.getsockname()[1]
        self.threads = []
        self.th = threading.Thread(target=self._loop, daemon=True)
        self.th.start()

    def _loop(self):
        while not self.stop_ev.is_set():
            try:
                conn, _ = self.lsock.accept()
            except (socket.timeout, OSError):
                continue
            t = threading.Thread(target=self._serve, args=(conn,), daemon=True)
            t.start()
            self.threads.append(t)

    def _serve(self, conn):
        try:
            conn.settimeout(2.0)
            self.behaviour(conn, self.stop_ev)
        except OSError:
            pass
        finally:
            conn.close()

    def close(self):
        self.stop_ev.set()
        self.th.join(2)
        for t in self.threads:
            t.join(2)
        self.lsock.close()


@pytest.fixture
def peer():
    made = []

    def make(behaviour):
        p = FakePeer(behaviour)
        made.append(p)
        return p
    yield make
    for p in made:
        p.close()


# ---------------------------------------------------------------------------- server

def test_server_answers_like_olsrd(server):
    port = server.address[1]
    lin = parse_txtinfo(raw_request(port, b"/lin\n"))
    assert lin.tables == {"links"} and [x.remote_ip for x in lin.links] == ["127.0.1.8", "127.0.1.9"]
    nei = parse_txtinfo(raw_request(port, b"/nei\n"))
    assert nei.tables == {"neighbors"} and nei.neighbors[0].mpr
    every = raw_request(port, b"/all\n")
    assert every == txtinfo_reply(b"/all\n", state()) and parse_txtinfo(every).version
    assert raw_request(port, b"/links\n") == b"error: 404 Not Found\n"
    http = raw_request(port, b"GET /lin HTTP/1.1\r\nHost: x\r\n\r\n")
    assert http.startswith(b"HTTP/1.1 200 OK\r\n") and parse_txtinfo(http).links
    # request arriving in pieces, then EOL
    with socket.create_connection((HOST, port), timeout=2) as s:
        s.sendall(b"/l")
        time.sleep(0.05)
        s.sendall(b"in\n")
        assert parse_txtinfo(s.recv(65536)).links
    # silent client: olsrd answers 408 after the request timeout
    t0 = time.monotonic()
    with socket.create_connection((HOST, port), timeout=2) as s:
        assert s.recv(100) == b"error: 408 Request Timeout\n"
    assert time.monotonic() - t0 < 1.5
    # state changes are served live
    server.box["state"] = state(lq=184, nlq=155)
    assert parse_txtinfo(raw_request(port, b"/lin\n")).links[0].cost == 2.279


def test_server_provider_none_and_errors():
    box = {"mode": "none"}

    def provider():
        if box["mode"] == "raise":
            raise RuntimeError("boom")
        return None
    with OlsrStandinServer(HOST, 0, provider, request_timeout=0.2) as srv:
        assert raw_request(srv.address[1], b"/lin\n") == b""
        box["mode"] = "raise"
        assert raw_request(srv.address[1], b"/lin\n") == b"error: 500 Internal Server Error\n"
    with OlsrStandinServer(HOST, 0, lambda: 42, request_timeout=0.2) as srv:     # not a state
        assert raw_request(srv.address[1], b"/lin\n") == b"error: 500 Internal Server Error\n"


def test_server_jsoninfo_and_restart_same_port():
    srv = OlsrStandinServer(HOST, 0, state, plugin="jsoninfo").start()
    port = srv.address[1]
    c = OlsrClient(HOST, port, plugin="jsoninfo", timeout=1.0)
    assert set(c.poll().tables) == {"links", "neighbors"}
    assert c.link_table()["127.0.1.8"].quality_pct == 100.0
    srv.stop()
    with pytest.raises(OlsrConnectError):
        c.poll()
    with OlsrStandinServer(HOST, port, state, plugin="jsoninfo"):      # SO_REUSEADDR: rebinding works
        c.next_attempt_time = 0
        assert c.poll().links


def test_server_refuses_non_loopback():
    with pytest.raises(ValueError):
        OlsrStandinServer("192.0.2.1", 0, state)
    with pytest.raises(ValueError):
        OlsrStandinServer(HOST, 0, state, plugin="netjson")
    with pytest.raises(ValueError):
        OlsrStandinServer(HOST, 70000, state)


# ---------------------------------------------------------------------------- client

def test_client_good_then_failures_keep_last_table(server):
    c = OlsrClient(HOST, server.address[1], timeout=0.5, stale_after=5.0, backoff_initial=0.2, backoff_max=1.0)
    assert c.stale and c.link_table() == {} and c.age() == float("inf")
    info = c.poll()
    assert info.tables == {"links", "neighbors"} and not c.stale
    tab = c.link_table()
    assert tab["127.0.1.8"].sym is True and tab["127.0.1.9"].sym is False
    server.stop()
    t0 = time.monotonic()
    delays = []
    for _ in range(4):
        with pytest.raises(OlsrConnectError):
            c.poll()
        delays.append(c.next_attempt_time - c.clock())
    assert time.monotonic() - t0 < 1.0
    assert c.stale and c.failures == 4 and c.link_table() == tab
    assert delays[0] == pytest.approx(0.2, abs=0.05) and delays[1] == pytest.approx(0.4, abs=0.05)
    assert delays[3] == pytest.approx(1.0, abs=0.05)                 # capped at backoff_max
    assert not c.due() and c.tick() is False and c.polls == 5        # tick respects the backoff


def test_client_connection_refused():
    s = socket.socket()
    s.bind((HOST, 0))
    port = s.getsockname()[1]
    s.close()                                                        # nothing listens there
    c = OlsrClient(HOST, port, timeout=0.5)
    t0 = time.monotonic()
    with pytest.raises(OlsrConnectError):
        c.poll()
    assert time.monotonic() - t0 < 0.5 and c.stale and c.last_error is not None
    assert c.tick() is False                                         # never raises


def test_client_silent_peer_times_out(peer):
    p = peer(lambda conn, stop: stop.wait(3))                        # accepts, never replies
    c = OlsrClient(HOST, p.port, timeout=0.3)
    t0 = time.monotonic()
    with pytest.raises(OlsrTimeoutError):
        c.poll()
    assert 0.25 < time.monotonic() - t0 < 0.8 and c.stale


def test_client_slow_dribbling_peer_times_out(peer):
    def dribble(conn, stop):
        conn.recv(100)
        for b in txtinfo_reply(b"/lin\n", state()):
            if stop.wait(0.02):
                return
            conn.sendall(bytes([b]))
    p = peer(dribble)
    c = OlsrClient(HOST, p.port, timeout=0.3)
    t0 = time.monotonic()
    with pytest.raises(OlsrTimeoutError):
        c.poll()
    assert time.monotonic() - t0 < 0.8


def test_client_huge_reply_and_garbage_keep_last_table(peer):
    box = {"mode": "good"}
    good = txtinfo_reply(b"/lin/nei\n", state())

    def serve(conn, stop):
        conn.recv(100)
        mode = box["mode"]
        if mode == "good":
            conn.sendall(good)
        elif mode == "huge":
            try:
                for _ in range(100):
                    conn.sendall(b"Table: Links\n" + b"x" * 65536)
            except OSError:
                pass
        elif mode == "garbage":
            conn.sendall(b"\x00\xffHTTP/9 nonsense\n\n\n")
        elif mode == "truncated":
            conn.sendall(good[:len(good) // 2 + 3])
        elif mode == "404":
            conn.sendall(b"error: 404 Not Found\n")
        elif mode == "empty":
            pass
    p = peer(serve)
    c = OlsrClient(HOST, p.port, timeout=1.0, max_bytes=64 * 1024)
    c.poll()
    tab = c.link_table()
    assert not c.stale
    for mode, exc in (("huge", OlsrReplyTooLarge), ("garbage", OlsrBadReply), ("truncated", OlsrBadReply),
                      ("404", OlsrRemoteError), ("empty", OlsrRemoteError)):
        box["mode"] = mode
        t0 = time.monotonic()
        with pytest.raises(exc):
            c.poll()
        assert time.monotonic() - t0 < 1.0
        assert c.stale and c.link_table() == tab and isinstance(c.last_error, OlsrClientError)
    box["mode"] = "good"
    c.poll()
    assert not c.stale and c.failures == 0 and c.last_error is None


def test_client_stale_by_age():
    now = [100.0]
    c = OlsrClient(HOST, 1, clock=lambda: now[0], stale_after=2.0)
    c.last_info, c.last_good_time = parse_txtinfo(txtinfo_reply(b"/lin", state())), 100.0
    assert not c.stale and c.age() == 0.0
    now[0] = 103.0
    assert c.stale and c.age() == 3.0


def test_client_rejects_hostnames():
    with pytest.raises(ValueError):
        OlsrClient("olsr.example.org")
    assert OlsrClient("localhost").host == "127.0.0.1"
    with pytest.raises(ValueError):
        OlsrClient(HOST, 70000)
    assert OlsrClient(HOST, plugin="jsoninfo").port == 9090 and OlsrClient(HOST).port == 2006


def test_info_port_defaults_per_plugin_and_rejects_bad_values():
    from mrslam.olsr.client import info_port
    assert info_port("txtinfo") == 2006 and info_port("jsoninfo", "") == 9090
    assert info_port("jsoninfo", "2006") == 2006 and info_port("txtinfo", 8080) == 8080
    for bad in ("abc", "0", 70000, "-1"):
        with pytest.raises(ValueError, match="1..65535"):
            info_port("txtinfo", bad)
    with pytest.raises(ValueError, match="txtinfo or jsoninfo"):
        info_port("httpinfo")
