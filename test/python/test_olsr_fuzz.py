"""Hypothesis fuzzing: the parsers either parse or raise OlsrParseError, nothing else."""


import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mrslam.olsr import OlsrParseError, parse_jsoninfo, parse_txtinfo

from olsr_fixtures import FIX  # noqa: E402 (this folder is on sys.path)

_PICK = ["0.9.8/01_converged/a/txtinfo_all.txt", "0.6.6.2/01_converged/b/txtinfo_all.txt",
         "0.6.6.2/01_converged/b/txtinfo_2ho.txt",
         "0.9.8/01_converged/protocol_variants/txtinfo_lin_curl_http_with_headers.txt",
         "0.9.8/05_node_c_stopped/timeseries/b_txtinfo_lin_t009.txt", "0.9.8/01_converged/a/jsoninfo_all.json",
         "0.6.6.2/01_converged/a/jsoninfo_all.json", "0.6.6.2/01_converged/a/jsoninfo_startup.json",
         "0.9.8/00_startup/a/jsoninfo_links.json",
         "0.9.8/01_converged/protocol_variants/jsoninfo_links_curl_http_with_headers.txt"]
SEEDS = [(FIX / p).read_bytes() for p in _PICK if (FIX / p).is_file()] or [b"Table: Links\n"]
PARSERS = [parse_txtinfo, parse_jsoninfo]
FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def check(parser, data):
    try:
        parser(data)
    except OlsrParseError:
        pass


@pytest.mark.parametrize("parser", PARSERS)
@FUZZ
@given(data=st.binary(max_size=2000))
def test_random_bytes(parser, data):
    check(parser, data)


@st.composite
def mutated(draw):
    data = bytearray(draw(st.sampled_from(SEEDS)))
    for _ in range(draw(st.integers(1, 8))):
        op = draw(st.sampled_from(["flip", "cut", "insert", "delete", "dup"]))
        if not data:
            break
        i = draw(st.integers(0, len(data) - 1))
        if op == "flip":
            data[i] = draw(st.integers(0, 255))
        elif op == "cut":
            del data[i:]
        elif op == "insert":
            data[i:i] = draw(st.sampled_from([b"\t", b"\n", b"\r\n", b"INFINITE", b"-1", b"nan", b"1e999", b"{",
                                              b"\"", b"Table: Links\n", b"YES", b"\xff", b"0.000", b"/32"]))
        elif op == "delete":
            del data[i:i + draw(st.integers(1, 20))]
        else:
            j = draw(st.integers(i, len(data)))
            data[i:i] = data[i:j]
    return bytes(data)


@pytest.mark.parametrize("parser", PARSERS)
@FUZZ
@given(data=mutated())
def test_mutated_real_fixtures(parser, data):
    check(parser, data)


_TOKENS = st.sampled_from(["Table: Links", "Table: Neighbors", "Table: Routes", "Table: Topology", "Table: MID",
                           "Local IP\tRemote IP\tHyst.\tLQ\tNLQ\tCost", "IP address\tSYM\tMPR\tMPRS\tWill.",
                           "IP address\tSYM\tMPR\tMPRS\tWill.\t2-hop count", "\t2hop interface adrress",
                           "Destination\tGateway IP\tMetric\tETX\tInterface", "Dest. IP\tLast hop IP\tLQ\tNLQ\tCost",
                           "10.0.0.1", "YES", "NO", "3", "1.000", "INFINITE", "0.00", "wlan0", "",
                           "Version: olsr.org - x", "error: 404 Not Found", "HTTP/1.0 200 OK", "#"])


@FUZZ
@given(lines=st.lists(st.lists(_TOKENS, max_size=7).map("\t".join), max_size=30))
def test_structured_txtinfo(lines):
    check(parse_txtinfo, "\n".join(lines))
    check(parse_txtinfo, "\r\n".join(lines).encode())


@FUZZ
@given(obj=st.recursive(st.none() | st.booleans() | st.integers() | st.floats(allow_nan=True) | st.text(max_size=8),
                        lambda c: st.lists(c, max_size=4) | st.dictionaries(
                            st.sampled_from(["links", "neighbors", "2hop", "routes", "topology", "version", "error",
                                             "localIP", "remoteIP", "linkQuality", "neighborLinkQuality", "linkCost",
                                             "ipAddress", "symmetric", "interfaces", "hna", "twoHopNeighbors"]),
                            c, max_size=6), max_leaves=20))
def test_structured_jsoninfo(obj):
    import json
    check(parse_jsoninfo, json.dumps({"pid": 1, "links": obj}) if not isinstance(obj, dict) else json.dumps(obj))


_REQ = st.one_of(st.binary(max_size=1100),
                 st.lists(st.sampled_from(["/", "//", "lin", "nei", "all", "2ho", "http", "plain", "GET ", " HTTP/1.1",
                                           " ", "\t", "\r\n", "\n", "con", "ver", "x", "links", "neighbours"]),
                          max_size=12).map(lambda xs: "".join(xs).encode()))


@FUZZ
@given(req=_REQ)
def test_standin_answers_any_request(req):
    from mrslam.olsr.standin import LinkState, NeighborState, NodeState, jsoninfo_reply, txtinfo_reply
    s = NodeState("10.0.0.1", links=[LinkState("10.0.0.2", 200, 30)], neighbors=[NeighborState("10.0.0.2")])
    out = txtinfo_reply(req, s)
    info = parse_txtinfo(out) if out.strip() else None
    assert info is None or info.error or info.tables
    out = jsoninfo_reply(req, s)
    assert parse_jsoninfo(out) is not None
