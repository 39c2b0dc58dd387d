"""txtinfo / jsoninfo parsers against every real olsrd 0.9.8 and 0.6.6.2 capture."""

import math

import pytest

from mrslam.olsr import (OlsrParseError, link_quality_pct, link_table, parse_jsoninfo,
                         parse_txtinfo)

from olsr_fixtures import FIX  # noqa: E402 (this folder is on sys.path)

pytestmark = pytest.mark.skipif(not FIX.is_dir(), reason="olsrd fixtures not available")


def _files(prefix):
    if not FIX.is_dir():
        return []
    return sorted(p for p in FIX.rglob("*" + prefix + "*") if p.is_file())


TXT = _files("txtinfo_")
JSON = [p for p in _files("jsoninfo_")]
EMPTY = {"0.6.6.2/01_converged/protocol_variants/txtinfo_lin_from_remote_host_denied.txt"}


def rd(rel):
    return (FIX / rel).read_bytes()


def test_fixture_inventory():
    assert len(TXT) >= 1000 and len(JSON) >= 600


@pytest.mark.parametrize("path", TXT, ids=lambda p: str(p.relative_to(FIX)))
def test_every_txtinfo_fixture_parses(path):
    rel = str(path.relative_to(FIX))
    data = path.read_bytes()
    if rel in EMPTY:
        assert data == b""
        with pytest.raises(OlsrParseError):
            parse_txtinfo(data)
        return
    info = parse_txtinfo(data)
    assert info.error or info.tables
    for ln in info.links:
        assert 0.0 <= ln.lq <= 1.0 and 0.0 <= ln.nlq <= 1.0
        assert 0.0 <= ln.quality_pct <= 100.0
        if ln.infinite:
            assert ln.quality_pct == 0.0
    # str input and CRLF line ends give the same result
    assert parse_txtinfo(data.decode("utf-8")) == info
    if b"\r\n" not in data:
        crlf = parse_txtinfo(data.replace(b"\n", b"\r\n"))
        assert (crlf.links, crlf.neighbors, crlf.routes, crlf.topology) == \
            (info.links, info.neighbors, info.routes, info.topology)


@pytest.mark.parametrize("path", JSON, ids=lambda p: str(p.relative_to(FIX)))
def test_every_jsoninfo_fixture_parses(path):
    info = parse_jsoninfo(path.read_bytes())
    assert info.error or info.tables
    for ln in info.links:
        assert 0.0 <= ln.lq <= 1.0 and 0.0 <= ln.nlq <= 1.0


def test_phase03_b_link_to_a_exact_values():
    info = parse_txtinfo(rd("0.9.8/03_loss30_a_both_directions/b/txtinfo_lin.txt"))
    assert info.flavour == "0.9.8" and info.tables == {"links"}
    ln = [x for x in info.links if x.remote_ip == "192.0.2.1"][0]
    assert (ln.local_ip, ln.hyst, ln.lq, ln.nlq, ln.cost) == ("192.0.2.2", 0.0, 0.721, 0.607, 2.279)
    assert ln.quality_pct == pytest.approx(100 * 0.721 * 0.607)
    tab = link_table(info)
    assert tab["192.0.2.1"].etx == 2.279 and tab["192.0.2.1"].sym is None
    assert tab["192.0.2.3"].quality_pct == 100.0
    j = parse_jsoninfo(rd("0.9.8/03_loss30_a_both_directions/b/jsoninfo_links.json"))
    jl = [x for x in j.links if x.remote_ip == "192.0.2.1"][0]
    assert (jl.lq, jl.nlq, jl.cost) == (0.721, 0.607, 2.279297)


def test_phase03_timeseries_steps_match_readme():
    ts = FIX / "0.9.8/03_loss30_a_both_directions/timeseries"
    seen = []
    for p in sorted(ts.glob("b_txtinfo_lin_t*.txt")):
        ln = [x for x in parse_txtinfo(p.read_bytes()).links if x.remote_ip == "192.0.2.1"][0]
        seen.append((ln.lq, ln.nlq, ln.cost))
    for want in [(0.788, 1.0, 1.269), (0.607, 0.796, 2.066), (0.561, 0.721, 2.471), (0.701, 0.497, 2.86)]:
        assert want in seen


def test_converged_all_tables_098():
    info = parse_txtinfo(rd("0.9.8/01_converged/a/txtinfo_all.txt"))
    assert info.tables == {"neighbors", "links", "routes", "hna", "mid", "topology", "gateways",
                           "interfaces", "two_hop", "sgw", "version"}
    assert info.version == "olsr.org - 0.9.8-git_38f58c06-hash_20d93311dd111aabb33f11a41cb604b3"
    nb = info.neighbor("192.0.2.2")
    assert (nb.sym, nb.mpr, nb.mprs, nb.willingness, nb.two_hop_count, nb.two_hop) == \
        (True, True, False, 3, 1, ["192.0.2.3"])
    assert [(r.destination, r.genmask, r.gateway, r.metric, r.etx, r.interface) for r in info.routes] == \
        [("192.0.2.2", 32, "192.0.2.2", 1, 1.0, "veth-a"), ("192.0.2.3", 32, "192.0.2.2", 2, 2.0, "veth-a")]
    assert len(info.topology) == 4 and info.interfaces[0].name == "veth-a"
    assert link_table(info)["192.0.2.2"].sym is True


def test_b_neighbours_are_mpr_selectors():
    info = parse_txtinfo(rd("0.9.8/01_converged/b/txtinfo_nei.txt"))
    assert {(n.ip, n.sym, n.mpr, n.mprs, n.two_hop_count) for n in info.neighbors} == \
        {("192.0.2.1", True, False, True, 0), ("192.0.2.3", True, False, True, 0)}


def test_infinite_startup_links():
    for v in ("0.9.8", "0.6.6.2"):
        info = parse_txtinfo(rd(v + "/00_startup/a/txtinfo_lin.txt"))
        ln = info.links[0]
        assert (ln.lq, ln.nlq, math.isinf(ln.cost), ln.quality_pct) == (0.0, 0.0, True, 0.0)
        assert math.isinf(link_table(info)["192.0.2.2"].etx)
    j = parse_jsoninfo(rd("0.9.8/00_startup/a/jsoninfo_links.json"))    # linkCost 4194304.000000
    assert math.isinf(j.links[0].cost) and j.links[0].quality_pct == 0.0


def test_infinite_with_lq_one_after_graceful_stop():
    info = parse_txtinfo(rd("0.9.8/05_node_c_stopped/timeseries/b_txtinfo_lin_t005.txt"))
    ln = [x for x in info.links if x.remote_ip == "192.0.2.3"][0]
    assert (ln.lq, ln.nlq, ln.infinite, ln.quality_pct) == (1.0, 0.0, True, 0.0)
    assert link_quality_pct(0.5, 1.0, math.inf) == 0.0


def test_out_of_range_lq_decays_and_rows_vanish():
    ts = FIX / "0.9.8/07_node_c_out_of_range/timeseries"
    lqs, gone = [], False
    for p in sorted(ts.glob("b_txtinfo_lin_t*.txt")):
        tab = link_table(parse_txtinfo(p.read_bytes()))
        if "192.0.2.3" in tab:
            assert not gone
            lqs.append(tab["192.0.2.3"].lq)
            assert tab["192.0.2.3"].nlq == 1.0
        else:
            gone = True
    assert gone and lqs[0] == 1.0 and lqs == sorted(lqs, reverse=True) and lqs[-1] == 0.0


def test_old_066_preamble_trailing_tabs_and_headers():
    data = rd("0.6.6.2/01_converged/a/txtinfo_all.txt")
    assert data.startswith(b"HTTP/1.0 200 OK\nContent-type: text/plain\n\n")
    info = parse_txtinfo(data)
    assert info.http_status == 200 and info.flavour == "0.6.6.2"
    assert info.links[0].hyst == 0.0 and info.links[0].cost == 1.0
    assert info.neighbor("192.0.2.2").two_hop_count == 1
    assert "version" not in info.tables and [r.metric for r in info.routes] == [1, 2]
    ver = parse_txtinfo(rd("0.6.6.2/01_converged/a/txtinfo_ver.txt"))
    assert ver.version.startswith("olsr.org -  0.6.6.2-git_b5e628f0")


def test_old_066_two_hop_rows_run_together():
    info = parse_txtinfo(rd("0.6.6.2/01_converged/b/txtinfo_2ho.txt"))
    assert info.two_hop == {"192.0.2.3": [], "192.0.2.1": []}
    info = parse_txtinfo(rd("0.6.6.2/01_converged/a/txtinfo_2ho.txt"))
    assert info.two_hop == {"192.0.2.2": ["192.0.2.3"]}


def test_composite_order_differs_between_versions():
    new = parse_txtinfo(rd("0.9.8/01_converged/protocol_variants/txtinfo_composite_lin_nei.txt"))
    old = parse_txtinfo(rd("0.6.6.2/01_converged/protocol_variants/txtinfo_composite_lin_nei.txt"))
    assert new.tables == old.tables == {"links", "neighbors"}
    assert link_table(new) == link_table(old)


def test_http_headers_and_errors():
    info = parse_txtinfo(rd("0.9.8/01_converged/protocol_variants/txtinfo_lin_curl_http_with_headers.txt"))
    assert info.http_status == 200 and info.headers["server"] == "OLSRD TXTINFO" and len(info.links) == 1
    assert parse_txtinfo(rd("0.9.8/01_converged/protocol_variants/txtinfo_GET_nei_HTTP1.0_raw.txt")).neighbors
    e = parse_txtinfo(rd("0.9.8/01_converged/protocol_variants/txtinfo_unknown_links_curl_http.txt"))
    assert (e.http_status, e.error, e.links) == (404, "404 Not Found", [])
    assert parse_txtinfo(rd("0.9.8/01_converged/a/txtinfo_config.txt")).error == "404 Not Found"
    assert parse_txtinfo(b"error: 403 Forbidden\n").error == "403 Forbidden"
    j = parse_jsoninfo(rd("0.9.8/01_converged/protocol_variants/jsoninfo_unknown_lin_raw.txt"))
    assert j.error == "404 Not Found"
    j = parse_jsoninfo(rd("0.9.8/01_converged/protocol_variants/jsoninfo_links_curl_http_with_headers.txt"))
    assert j.links[0].cost == 1.0 and j.flavour == "0.9.8"


LINKS_HDR = b"Table: Links\nLocal IP\tRemote IP\tHyst.\tLQ\tNLQ\tCost\n"


def test_truncated_and_garbled_replies_raise():
    good = rd("0.9.8/01_converged/protocol_variants/txtinfo_lin_curl_http_with_headers.txt")
    with pytest.raises(OlsrParseError, match="truncated"):
        parse_txtinfo(good[:-10])                     # shorter than Content-Length
    with pytest.raises(OlsrParseError):
        parse_txtinfo(good[:100])                     # cut inside the headers
    lin = rd("0.9.8/01_converged/b/txtinfo_lin.txt")
    with pytest.raises(OlsrParseError):
        parse_txtinfo(lin[:-20])                      # cut inside a row
    for bad in (b"", b"\n\n", b"hello world\n", b"Table: Links\n", b"\xff\xfe\x00garbage",
                LINKS_HDR + b"1.2.3.4\t5.6.7.8\t0.000\tnan\t1.000\t1.000\n",
                LINKS_HDR + b"1.2.3.4\t5.6.7.999\t0.000\t1.000\t1.000\t1.000\n",
                LINKS_HDR + b"1.2.3.4\t5.6.7.8\t0.000\t1.500\t1.000\t1.000\n",
                LINKS_HDR + b"1.2.3.4\t5.6.7.8\t0.000\t1.000\t1.000\n",
                LINKS_HDR + b"1.2.3.4\t5.6.7.8\t0.000\t1.000\t1.000\t1.0\n"):
        with pytest.raises(OlsrParseError):
            parse_txtinfo(bad)
    for bad in (b"", b"{", b"[]", b"{}", b'{"links": 3}', b'{"links": [{"localIP": "1.2.3.4"}]}', b"\x00\xff",
                b'{"links": [{"localIP": "1.2.3.4","remoteIP": "1.2.3.5","linkQuality": true,'
                b'"neighborLinkQuality": 1.0,"linkCost": 1.0}]}', b"[" * 100000):
        with pytest.raises(OlsrParseError):
            parse_jsoninfo(bad)
    with pytest.raises(OlsrParseError):
        parse_txtinfo(12345)


def test_jsoninfo_066_fixed_point_and_startup_bug():
    j = parse_jsoninfo(rd("0.6.6.2/01_converged/a/jsoninfo_links.json"))
    assert j.flavour == "0.6.6.2" and (j.links[0].lq, j.links[0].cost) == (1.0, 1.0)   # linkCost 1024
    r = parse_jsoninfo(rd("0.6.6.2/01_converged/a/jsoninfo_routes.json"))
    assert [x.etx for x in r.routes] == [1.0, 2.0]                                    # rtpMetricCost 2048
    n = parse_jsoninfo(rd("0.6.6.2/01_converged/a/jsoninfo_neighbors.json"))
    assert n.neighbors[0].two_hop == ["192.0.2.3"] and n.neighbors[0].mpr
    raw = rd("0.6.6.2/01_converged/a/jsoninfo_startup.json")
    assert raw.startswith(b"{,")
    assert "config" in parse_jsoninfo(raw).tables
    s = parse_jsoninfo(rd("0.6.6.2/00_startup/a/jsoninfo_links.json"))
    assert all(math.isinf(x.cost) for x in s.links if x.lq < 0.1 or x.nlq < 0.1)


def test_txtinfo_and_jsoninfo_agree_on_converged_links():
    for v in ("0.9.8", "0.6.6.2"):
        for node in "abc":
            t = link_table(parse_txtinfo(rd("%s/01_converged/%s/txtinfo_lin.txt" % (v, node))))
            j = link_table(parse_jsoninfo(rd("%s/01_converged/%s/jsoninfo_links.json" % (v, node))))
            assert t.keys() == j.keys()
            for ip in t:
                assert t[ip].quality_pct == pytest.approx(j[ip].quality_pct, abs=0.2)


def test_link_table_takes_best_of_several_links():
    text = (b"Table: Links\nLocal IP\tRemote IP\tHyst.\tLQ\tNLQ\tCost\n"
            b"10.0.0.1\t10.0.0.2\t0.000\t0.500\t0.500\t4.000\n"
            b"10.0.1.1\t10.0.0.2\t0.000\t0.900\t1.000\t1.111\n"
            b"10.0.2.1\t10.0.0.2\t0.000\t1.000\t1.000\tINFINITE\n\n"
            b"Table: Neighbors\nIP address\tSYM\tMPR\tMPRS\tWill.\t2-hop count\n"
            b"10.0.0.2\tYES\tNO\tNO\t3\t0\n\n")
    tab = link_table(parse_txtinfo(text))
    assert tab["10.0.0.2"].lq == 0.9 and tab["10.0.0.2"].etx == 1.111 and tab["10.0.0.2"].sym is True
    assert tab["10.0.0.2"].quality_pct == pytest.approx(90.0)


def test_config_dump_is_recognised():
    info = parse_txtinfo(rd("0.9.8/01_converged/a/txtinfo_con.txt"))
    assert info.tables == {"config"} and info.version.startswith("olsr.org - 0.9.8")
    assert parse_jsoninfo(rd("0.9.8/01_converged/a/jsoninfo_olsrd.conf.txt")).config_text


def test_error_type_and_wrong_parser_hints():
    assert issubclass(OlsrParseError, ValueError)
    with pytest.raises(OlsrParseError, match="jsoninfo"):
        parse_txtinfo(rd("0.9.8/01_converged/a/jsoninfo_links.json"))
    with pytest.raises(OlsrParseError, match="txtinfo"):
        parse_jsoninfo(rd("0.9.8/01_converged/a/txtinfo_lin.txt"))
