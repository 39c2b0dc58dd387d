"""The olsrd stand-in formatter: byte-exact against real 0.9.8 captures, round trips."""

import itertools
import random

import pytest

from mrslam.olsr import link_table, parse_jsoninfo, parse_txtinfo
from mrslam.olsr.standin import (LINK_COST_BROKEN, InterfaceState, LinkState, NeighborState, NodeState, RouteState,
                                 TopologyState, cost_text, format_txtinfo, fpmtoa, jsoninfo_reply, link_cost_fpm,
                                 lq_text, lq_to_byte, parse_request, state_from_info, txtinfo_reply)

from olsr_fixtures import FIX  # noqa: E402 (this folder is on sys.path)
needs_fix = pytest.mark.skipif(not FIX.is_dir(), reason="olsrd fixtures not available")
C098 = FIX / "0.9.8" / "01_converged"
DATE = "Sat, 12 Dec 2026 20:57:07 GMT"


def node_a():
    """Node a of the 01_converged capture (a - b - c, b is MPR)."""
    full = [("192.0.2.2", "192.0.2.1"), ("192.0.2.1", "192.0.2.2"), ("192.0.2.3", "192.0.2.2"),
            ("192.0.2.2", "192.0.2.3")]
    return NodeState(
        "192.0.2.1", links=[LinkState("192.0.2.2", 255, 255)],
        neighbors=[NeighborState("192.0.2.2", True, True, False, 3, ["192.0.2.3"])],
        routes=[RouteState("192.0.2.2", "192.0.2.2", 1, 1024, "veth-a"),
                RouteState("192.0.2.3", "192.0.2.2", 2, 2048, "veth-a")],
        topology=[TopologyState(d, l, 255, 255) for d, l in full],
        interfaces=[InterfaceState("veth-a", "192.0.2.1", "255.255.255.0", "192.0.2.255", wlan=False)])


def node_b():
    full = [("192.0.2.2", "192.0.2.1"), ("192.0.2.1", "192.0.2.2"), ("192.0.2.3", "192.0.2.2"),
            ("192.0.2.2", "192.0.2.3")]
    return {"main_ip": "192.0.2.2",            # dict form, as a state_provider may return it
            "links": [("192.0.2.1", 255, 255), {"remote_ip": "192.0.2.3", "lq": 255, "nlq": 255}],
            "neighbors": [NeighborState("192.0.2.3", True, False, True), NeighborState("192.0.2.1", True, False, True)],
            "routes": [RouteState("192.0.2.1", "192.0.2.1", 1, 1024, "veth-b"),
                       RouteState("192.0.2.3", "192.0.2.3", 1, 1024, "veth-b")],
            "topology": [TopologyState(d, l, 255, 255) for d, l in full],
            "interfaces": [InterfaceState("veth-b", "192.0.2.2", "255.255.255.0", "192.0.2.255", wlan=False)]}


CASES = [
    (b"/all\n", "a/txtinfo_all.txt"), (b"/runtime\n", "a/txtinfo_runtime.txt"), (b"/nei\n", "a/txtinfo_nei.txt"),
    (b"/lin\n", "a/txtinfo_lin.txt"), (b"/rou\n", "a/txtinfo_rou.txt"), (b"/top\n", "a/txtinfo_top.txt"),
    (b"/hna\n", "a/txtinfo_hna.txt"), (b"/mid\n", "a/txtinfo_mid.txt"), (b"/gat\n", "a/txtinfo_gat.txt"),
    (b"/int\n", "a/txtinfo_int.txt"), (b"/2ho\n", "a/txtinfo_2ho.txt"), (b"/sgw\n", "a/txtinfo_sgw.txt"),
    (b"/neighbours\n", "a/txtinfo_neighbours.txt"), (b"/ver\n", "a/txtinfo_ver.txt"),
    (b"/startup\n", "a/txtinfo_startup.txt"), (b"/config\n", "a/txtinfo_config.txt"),
    (b"/plugins\n", "a/txtinfo_plugins.txt"),
    (b"/lin/nei\n", "protocol_variants/txtinfo_composite_lin_nei.txt"),
    (b"/\n", "protocol_variants/txtinfo_slash_everything.txt"),
    (b"\n", "protocol_variants/txtinfo_emptyline_everything.txt"),
    (b"/links\n", "protocol_variants/txtinfo_unknown_links.txt"),
    (b"/http/lin\n", "protocol_variants/txtinfo_http_prefix_lin.txt"),
    (b"GET /nei HTTP/1.0\r\n", "protocol_variants/txtinfo_GET_nei_HTTP1.0_raw.txt"),
    (b"GET /lin HTTP/1.1\r\nHost: 127.0.0.1:2006\r\nUser-Agent: curl/7.88.1\r\nAccept: */*\r\n\r\n",
     "protocol_variants/txtinfo_lin_curl_http_with_headers.txt"),
    (b"GET /links HTTP/1.1\r\nHost: 127.0.0.1:2006\r\n\r\n", "protocol_variants/txtinfo_unknown_links_curl_http.txt"),
]


@needs_fix
@pytest.mark.parametrize("req,rel", CASES, ids=[c[1] for c in CASES])
def test_byte_exact_against_real_098_node_a(req, rel):
    assert txtinfo_reply(req, node_a(), date=DATE) == (C098 / rel).read_bytes()


@needs_fix
@pytest.mark.parametrize("cmd", ["all", "nei", "lin", "rou", "2ho", "top", "int"])
def test_byte_exact_against_real_098_node_b(cmd):
    assert txtinfo_reply(("/%s\n" % cmd).encode(), node_b()) == (C098 / "b" / ("txtinfo_%s.txt" % cmd)).read_bytes()


@needs_fix
def test_lossy_link_row_matches_phase03_capture():
    # b's links in phase 03: LQ 184/255 -> 0.721, NLQ 155/255 -> 0.607, cost 2.279
    s = NodeState("192.0.2.2", links=[LinkState("192.0.2.1", 184, 155), LinkState("192.0.2.3", 255, 255)])
    assert txtinfo_reply(b"/lin\n", s) == (FIX / "0.9.8/03_loss30_a_both_directions/b/txtinfo_lin.txt").read_bytes()


@needs_fix
def test_quantisation_and_cost_reproduce_every_captured_link_row():
    inv = {lq_text(v): v for v in range(256)}
    assert len(inv) == 256                      # 256 distinct texts: value/255 is recoverable
    rows = 0
    for p in FIX.rglob("*txtinfo_*"):
        for info_link in parse_txtinfo(p.read_bytes()).links if p.stat().st_size else []:
            lq, nlq = inv["%.3f" % info_link.lq], inv["%.3f" % info_link.nlq]
            want = "INFINITE" if info_link.infinite else "%.3f" % info_link.cost
            cost = link_cost_fpm(lq, nlq)
            if "0.6.6.2" in p.parts:    # the old code rounds ties up (fpmtoa), 0.9.8 prints %.3f
                assert (fpmtoa(cost) if cost < LINK_COST_BROKEN else "INFINITE") == want
            else:
                assert cost_text(cost) == want
            rows += 1
    assert rows > 100


def test_numbers():
    assert [lq_text(v) for v in (0, 1, 25, 128, 254, 255)] == ["0.000", "0.004", "0.098", "0.502", "0.995", "1.000"]
    assert cost_text(link_cost_fpm(24, 255)) == "INFINITE" and cost_text(link_cost_fpm(255, 24)) == "INFINITE"
    assert cost_text(link_cost_fpm(25, 255)) == "10.199"
    assert cost_text(link_cost_fpm(255, 255)) == "1.000"
    assert lq_to_byte(1.0) == 255 and lq_to_byte(0.0) == 0 and lq_to_byte(-1) == 0 and lq_to_byte(2) == 255


def test_parse_request_rules():
    assert parse_request(b"/lin\n") == ("/lin", False, None)
    assert parse_request(b"  //lin//nei///  \r\n") == ("/lin//nei", False, None)
    assert parse_request(b"GET /lin HTTP/1.1\r\n") == ("/lin", True, None)
    assert parse_request(b"get /plain/lin http/1.0") == ("/lin", False, None)
    assert parse_request(b"/http") == ("", True, None)
    assert parse_request(b"POST /lin HTTP/1.1") == ("POST /lin HTTP/1.1", False, None)
    assert parse_request(b"x" * 2000)[2] == 413
    s = node_a()
    assert txtinfo_reply(b"/lin//nei", s) == txtinfo_reply(b"/nei/lin", s)          # fixed order
    assert txtinfo_reply(b"/lin/xyz", s) == b"error: 404 Not Found\n"
    assert txtinfo_reply(b"/LIN", s) == b"error: 404 Not Found\n"
    assert txtinfo_reply(b"/plain/lin", s) == txtinfo_reply(b"/lin", s)
    assert txtinfo_reply(b"x" * 2000, s) == b"error: 413 Request Entity Too Large\n"
    assert txtinfo_reply(b"/lin", s, status=408) == b"error: 408 Request Timeout\n"
    assert txtinfo_reply(b"/con", s).startswith(b"#\n# Configuration file for olsr.org - 0.9.8")
    hdr = txtinfo_reply(b"/http/lin", s, date=DATE)
    head, body = hdr.split(b"\r\n\r\n", 1)
    assert b"Content-Length: %-12d\r\n" % len(body) in head + b"\r\n"


def _random_state(rnd):
    me = "10.234.100.1"
    ips = ["10.234.100.%d" % k for k in range(2, 2 + rnd.randint(0, 6))]
    return NodeState(
        me, links=[LinkState(ip, rnd.randint(0, 255), rnd.randint(0, 255)) for ip in ips],
        neighbors=[NeighborState(ip, rnd.random() < .7, rnd.random() < .5, rnd.random() < .5, rnd.randint(0, 7),
                                 rnd.sample(ips, rnd.randint(0, len(ips)))) for ip in ips],
        routes=[RouteState(ip, rnd.choice(ips), rnd.randint(1, 5), rnd.choice([1024, 1500, 99999, 0xFFFFFFFF]))
                for ip in ips],
        topology=[TopologyState(a, b, rnd.randint(0, 255), rnd.randint(0, 255))
                  for a, b in itertools.permutations(ips[:3], 2)])


@pytest.mark.parametrize("seed", range(20))
def test_round_trip_txtinfo_and_jsoninfo(seed):
    rnd = random.Random(seed)
    s = _random_state(rnd)
    for req, parse in ((b"/all\n", parse_txtinfo), (b"/http/all\n", parse_txtinfo),
                       (b"/all\n", lambda b: parse_jsoninfo(b)), (b"GET /all HTTP/1.1\r\n", parse_jsoninfo)):
        reply = (txtinfo_reply if parse is parse_txtinfo else jsoninfo_reply)(req, s)
        info = parse(reply)
        assert [(x.remote_ip, x.local_ip) for x in info.links] == [(x.remote_ip, s.main_ip) for x in s.links]
        for got, want in zip(info.links, s.links):
            assert "%.3f" % got.lq == lq_text(want.lq) and "%.3f" % got.nlq == lq_text(want.nlq)
            c = link_cost_fpm(want.lq, want.nlq)
            if got.infinite:
                assert cost_text(c) == "INFINITE"
            else:
                assert got.cost == pytest.approx(c / 1024.0, abs=5e-4)
        assert [(n.ip, n.sym, n.mpr, n.mprs, n.willingness, n.two_hop_count) for n in info.neighbors] == \
            [(n.ip, n.sym, n.mpr, n.mprs, n.willingness, len(n.two_hop)) for n in s.neighbors]
        assert info.two_hop == {n.ip: list(n.two_hop) for n in s.neighbors}
        assert [(r.destination, r.gateway, r.metric) for r in info.routes] == \
            [(r.destination, r.gateway, r.metric) for r in s.routes]
        assert len(info.topology) == len(s.topology) and info.version == s.version
        assert set(link_table(info)) == {x.remote_ip for x in s.links}


def test_jsoninfo_098_shape():
    s = node_a()
    s.links.append(LinkState("192.0.2.9", 10, 255))
    line = jsoninfo_reply(b"/links\n", s)
    assert line.endswith(b"}\n") and line.count(b"\n") == 1 and line.startswith(b'{"pid": ')
    assert b'"linkCost": 4194304.000000' in line and b'"linkQuality": 1.000000' in line
    assert parse_jsoninfo(line).links[1].infinite
    assert b'"error": "404 Not Found"' in jsoninfo_reply(b"/lin\n", s)
    assert parse_jsoninfo(jsoninfo_reply(b"/neighbours\n", s)).tables == {"links", "neighbors"}
    assert parse_jsoninfo(jsoninfo_reply(b"/links/neighbors\n", s)).tables == {"links", "neighbors"}
    txt = format_txtinfo(s, ["links"])
    assert txt.startswith("Table: Links\n") and txt.endswith("\n\n")


@needs_fix
@pytest.mark.parametrize("cmd,key", [("links", "links"), ("neighbors", "neighbors"), ("routes", "routes"),
                                     ("topology", "topology"), ("2hop", "2hop"), ("version", "version")])
def test_jsoninfo_field_names_and_order_match_real_098(cmd, key):
    import json
    real = json.loads((C098 / "a" / ("jsoninfo_%s.json" % cmd)).read_bytes())
    ours = json.loads(jsoninfo_reply(("/%s\n" % cmd).encode(), node_a()))
    assert list(ours) == list(real)
    if isinstance(real[key], list):
        assert list(ours[key][0]) == list(real[key][0])
    else:
        assert list(ours[key]) == list(real[key])
    all_real = json.loads((C098 / "a" / "jsoninfo_runtime.json").read_bytes())
    assert list(json.loads(jsoninfo_reply(b"/runtime\n", node_a()))) == list(all_real)


def _replayable():
    out = []
    for p in sorted((FIX / "0.9.8").rglob("*txtinfo_*.txt")) if FIX.is_dir() else []:
        if "protocol_variants" in p.parts:
            continue
        cmd = p.stem.split("txtinfo_", 1)[1].rsplit("_t", 1)[0] if "timeseries" in p.parts else \
            p.stem.split("txtinfo_", 1)[1]
        if cmd in ("con",):
            continue
        out.append((p, cmd))
    return out


REPLAY = _replayable()


@needs_fix
def test_replay_inventory():
    assert len(REPLAY) > 400


@pytest.mark.parametrize("path,cmd", REPLAY, ids=[str(p.relative_to(FIX)) for p, _ in REPLAY])
def test_replay_every_098_capture_byte_exact(path, cmd):
    """Real capture -> parse -> NodeState -> stand-in reply for the same request == the capture."""
    data = path.read_bytes()
    info = parse_txtinfo(data)
    assert txtinfo_reply(("/%s\n" % cmd).encode(), state_from_info(info)) == data
