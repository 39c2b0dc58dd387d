"""An olsrd 0.9.8 stand-in: txtinfo (and jsoninfo) output from a node's state.

The formatter prints the txtinfo tables byte for byte as olsrd 0.9.8
(lib/info + txtinfo 1.1) does, and answers request lines like lib/info's
``ipc_action``: the line is cut at the first EOL, trimmed, a
``GET <path> HTTP/1.x`` line is unwrapped (and gets HTTP headers), trailing
and repeated slashes are dropped, ``/http`` forces and ``/plain`` suppresses
headers, commands are matched exactly (composites such as ``/lin/nei`` are
OR-ed; the output order is fixed), an empty request or ``/`` gives
everything, anything else is ``error: 404 Not Found`` (or an HTTP 404 with
``Content-Length: 0`` when headers are on).

Numbers follow etx_ff: LQ and NLQ are 8-bit values (0..255) printed through
olsrd's 10-bit fixed point (``fpmtoa((v << 10) / 255)``, three decimals);
the link cost is ``((255 * 255) << 10) / (LQ * NLQ)`` in fixed point,
printed ``%.3f``, or ``INFINITE`` when LQ or NLQ is below 25 (MINIMAL_USEFUL_LQ
0.1); route ETX is the fixed-point sum of the link costs on the path.

(0.6.6.2 rounds an exact tie such as 1.0625 up, ``1.063``; 0.9.8's ``%.3f``
prints ``1.062``: the stand-in follows 0.9.8.)  Every link row of the real
captures is reproduced from its 8-bit values (see test_olsr_standin.py).

jsoninfo (:func:`jsoninfo_reply`): the 0.9.8 one-line layout (``pid``,
``systemTime``, ``timeSinceStartup``, ``configurationChecksum``, then the
sections in lib/info order, ``%f`` floats, broken link cost
``4194304.000000``) for ``/neighbors /links /routes /hna /mid /topology
/gateways /interfaces /2hop /sgw /pudposition /version /neighbours /runtime
/all /startup``; ``/config``, ``/plugins`` and ``/olsrd.conf`` are not
served (404).  Timer and sequence fields carry plausible constants.

Node state (what ``state_provider()`` returns for the server) is a
:class:`NodeState`; a plain dict with the same field names is accepted too
(see :func:`coerce_state`).  8-bit LQ values make the output exactly what a
daemon could print; :func:`lq_to_byte` converts a [0, 1] ratio.
"""

import email.utils
import os
import time
from dataclasses import dataclass, field, fields
from typing import List, Optional, Sequence

__all__ = [
    "VERSION_098", "LINK_COST_BROKEN", "ROUTE_COST_BROKEN", "LinkState", "NeighborState",
    "RouteState", "TopologyState", "InterfaceState", "NodeState", "coerce_state",
    "lq_to_byte", "fpmtoa", "lq_text", "link_cost_fpm", "cost_text", "route_cost_text",
    "parse_request", "txtinfo_reply", "jsoninfo_reply", "format_txtinfo", "state_from_info",
]

VERSION_098 = "olsr.org - 0.9.8-git_38f58c06-hash_20d93311dd111aabb33f11a41cb604b3"
FPM_BIT = 10
LINK_COST_BROKEN = 1 << 22
ROUTE_COST_BROKEN = 0xFFFFFFFF
MINIMAL_USEFUL_LQ8 = int(255 * 0.1)      # 25
REQUEST_BUFFER = 1024                    # lib/info req_buffer

GATEWAYS_HEADER = ("Status Gateway IP                                    ETX             "
                   "Hopcnt Uplink    Downlnk   IPv4    IPv6 Prefix")
SGW_HEADER = (" Originator      Prefix                          Uplink    Downlink  PathCost   "
              "IPv4 IPv4-NAT IPv6 Tunnel-Name     Destination     Cost")


# --------------------------------------------------------------------------- numbers

def lq_to_byte(ratio):
    """[0, 1] delivery ratio -> olsrd's 8-bit LQ value (truncated like etx_ff)."""
    r = float(ratio)
    if not r > 0.0:
        return 0
    return min(255, int(r * 255.0))


def fpmtoa(a):
    """olsrd's fpmtoa(): 10-bit fixed point -> '%d.%03d' with rounding of the fraction."""
    return "%d.%03d" % (a >> FPM_BIT, (1000 * (a & ((1 << FPM_BIT) - 1)) + (1 << (FPM_BIT - 1))) >> FPM_BIT)


def lq_text(v):
    """8-bit LQ/NLQ -> the three-decimal text olsrd prints."""
    return fpmtoa((int(v) << FPM_BIT) // 255)


def link_cost_fpm(lq, nlq):
    """etx_ff link cost in fixed point (1024 = 1.0) from 8-bit LQ and NLQ."""
    lq, nlq = int(lq), int(nlq)
    if lq < MINIMAL_USEFUL_LQ8 or nlq < MINIMAL_USEFUL_LQ8:
        return LINK_COST_BROKEN
    cost = ((255 * 255) << FPM_BIT) // (lq * nlq)
    if cost >= LINK_COST_BROKEN:
        return LINK_COST_BROKEN
    return max(cost, 1)


def cost_text(cost):
    """Link/topology cost text: INFINITE at or above LINK_COST_BROKEN, else %.3f."""
    return "INFINITE" if cost >= LINK_COST_BROKEN else "%.3f" % (cost / 1024.0)


def route_cost_text(cost):
    """Route ETX text: INFINITE only for ROUTE_COST_BROKEN, else %.3f."""
    return "INFINITE" if cost >= ROUTE_COST_BROKEN else "%.3f" % (cost / 1024.0)


# --------------------------------------------------------------------------- state

@dataclass
class LinkState:
    """A link of this node to ``remote_ip``; lq/nlq are 8-bit (0..255)."""
    remote_ip: str
    lq: int
    nlq: int
    local_ip: Optional[str] = None        # default: NodeState.main_ip
    interface: Optional[str] = None       # default: first interface name


@dataclass
class NeighborState:
    ip: str
    sym: bool = True
    mpr: bool = False
    mprs: bool = False
    willingness: int = 3
    two_hop: Sequence[str] = ()           # 2-hop addresses reachable through this neighbour
    two_hop_count: Optional[int] = None   # printed "2-hop count"; default len(two_hop)

    def count(self):
        return len(self.two_hop) if self.two_hop_count is None else self.two_hop_count


@dataclass
class RouteState:
    destination: str
    gateway: str
    metric: int
    cost: int                             # fixed point (1024 = 1.0), ROUTE_COST_BROKEN = broken
    interface: Optional[str] = None
    genmask: int = 32


@dataclass
class TopologyState:
    destination: str
    last_hop: str
    lq: int
    nlq: int


@dataclass
class InterfaceState:
    name: str = "wlan0"
    address: str = "0.0.0.0"
    netmask: str = "255.255.255.0"
    broadcast: str = "0.0.0.255"
    state: str = "UP"
    mtu: int = 1472
    wlan: bool = True


@dataclass
class NodeState:
    """Everything the stand-in prints for one node."""
    main_ip: str
    links: List[LinkState] = field(default_factory=list)
    neighbors: List[NeighborState] = field(default_factory=list)
    routes: List[RouteState] = field(default_factory=list)
    topology: List[TopologyState] = field(default_factory=list)
    interfaces: Optional[List[InterfaceState]] = None    # default: one wlan0 with main_ip
    hna: List[tuple] = field(default_factory=list)       # (network/len, gateway)
    mid: List[tuple] = field(default_factory=list)       # (main ip, alias, ...)
    version: str = VERSION_098
    pid: int = field(default_factory=os.getpid)
    uptime_ms: int = 0
    system_time: Optional[int] = None                   # epoch s; default: time.time()

    def iface_list(self):
        if self.interfaces:
            return list(self.interfaces)
        parts = self.main_ip.split(".")
        bcast = ".".join(parts[:3] + ["255"]) if len(parts) == 4 else "::"
        return [InterfaceState("wlan0", self.main_ip, "255.255.255.0", bcast)]


def _coerce(cls, v):
    if isinstance(v, cls):
        return v
    if isinstance(v, dict):
        names = {f.name for f in fields(cls)}
        return cls(**{k: x for k, x in v.items() if k in names})
    if isinstance(v, (tuple, list)):
        return cls(*v)
    raise TypeError("cannot make a %s from %r" % (cls.__name__, v))


def coerce_state(state):
    """A NodeState, or a dict with NodeState's fields (items as dicts/tuples) -> NodeState."""
    if isinstance(state, NodeState):
        return state
    if not isinstance(state, dict):
        raise TypeError("state_provider must return a NodeState or a dict, got %r" % type(state))
    s = NodeState(main_ip=state["main_ip"])
    for name in ("hna", "mid", "version", "pid", "uptime_ms", "system_time"):
        if name in state:
            setattr(s, name, state[name])
    s.links = [_coerce(LinkState, x) for x in state.get("links", ())]
    s.neighbors = [_coerce(NeighborState, x) for x in state.get("neighbors", ())]
    s.routes = [_coerce(RouteState, x) for x in state.get("routes", ())]
    s.topology = [_coerce(TopologyState, x) for x in state.get("topology", ())]
    if state.get("interfaces"):
        s.interfaces = [_coerce(InterfaceState, x) for x in state["interfaces"]]
    return s


_LQ_TEXT_TO_BYTE = None


def _lq_byte(x):
    """A parsed LQ (three decimals) -> the 8-bit value olsrd printed it from."""
    global _LQ_TEXT_TO_BYTE
    if _LQ_TEXT_TO_BYTE is None:
        _LQ_TEXT_TO_BYTE = {lq_text(v): v for v in range(256)}
    return _LQ_TEXT_TO_BYTE.get("%.3f" % x, lq_to_byte(x))


def _cost_fpm(etx, broken):
    if etx == float("inf"):
        return broken
    c = int(round(etx * 1024.0))
    for cand in (c, c - 1, c + 1):              # pick a value that prints back identically
        if "%.3f" % (cand / 1024.0) == "%.3f" % etx:
            return cand
    return c


def state_from_info(info):
    """A parsed :class:`~mrslam.olsr.model.OlsrInfo` -> NodeState (replay a real daemon's tables).

    LQ values are mapped back to their 8-bit values, costs to fixed point, so the
    stand-in prints the same tables (tested on every 0.9.8 capture).
    """
    local = [ln.local_ip for ln in info.links]
    main = local[0] if local else (info.interfaces[0].fields[2] if info.interfaces and
                                   len(info.interfaces[0].fields) > 2 else "0.0.0.0")
    s = NodeState(main_ip=main, version=info.version or VERSION_098)
    s.links = [LinkState(ln.remote_ip, _lq_byte(ln.lq), _lq_byte(ln.nlq), ln.local_ip) for ln in info.links]
    s.neighbors = [NeighborState(n.ip, n.sym, n.mpr, n.mprs, n.willingness, tuple(n.two_hop or ()),
                                 n.two_hop_count) for n in info.neighbors]
    s.routes = [RouteState(r.destination, r.gateway, r.metric, _cost_fpm(r.etx, ROUTE_COST_BROKEN),
                           r.interface, r.genmask) for r in info.routes]
    s.topology = [TopologyState(t.destination, t.last_hop, _lq_byte(t.lq), _lq_byte(t.nlq))
                  for t in info.topology]
    ifs = []
    for i in info.interfaces:
        f = list(i.fields) + [""] * 5
        ifs.append(InterfaceState(i.name, f[2], f[3], f[4], i.state, int(f[0]) if f[0].isdigit() else 1472,
                                  f[1] == "Yes"))
    s.interfaces = ifs or None
    s.hna, s.mid = list(info.hna), list(info.mid)
    return s


# --------------------------------------------------------------------------- txtinfo tables

def _yn(b):
    return "YES" if b else "NO"


def _t_neighbors(s):
    out = ["Table: Neighbors\nIP address\tSYM\tMPR\tMPRS\tWill.\t2-hop count\n"]
    for n in s.neighbors:
        out.append("%s\t%s\t%s\t%s\t%d\t%d\n" % (n.ip, _yn(n.sym), _yn(n.mpr), _yn(n.mprs),
                                                 n.willingness, n.count()))
    return "".join(out) + "\n"


def _t_links(s):
    out = ["Table: Links\nLocal IP\tRemote IP\tHyst.\tLQ\tNLQ\tCost\n"]
    for ln in s.links:
        out.append("%s\t%s\t0.000\t%s\t%s\t%s\n" % (ln.local_ip or s.main_ip, ln.remote_ip, lq_text(ln.lq),
                                                   lq_text(ln.nlq), cost_text(link_cost_fpm(ln.lq, ln.nlq))))
    return "".join(out) + "\n"


def _t_routes(s):
    out = ["Table: Routes\nDestination\tGateway IP\tMetric\tETX\tInterface\n"]
    default_if = s.iface_list()[0].name
    for r in s.routes:
        out.append("%s/%d\t%s\t%d\t%s\t%s\t\n" % (r.destination, r.genmask, r.gateway, r.metric,
                                                  route_cost_text(r.cost), r.interface or default_if))
    return "".join(out) + "\n"


def _t_hna(s):
    return "Table: HNA\nDestination\tGateway\n" + "".join("\t".join(h) + "\n" for h in s.hna) + "\n"


def _t_mid(s):
    return "Table: MID\nIP address\t(Alias)+\n" + "".join("\t".join(m) + "\n" for m in s.mid) + "\n"


def _t_topology(s):
    out = ["Table: Topology\nDest. IP\tLast hop IP\tLQ\tNLQ\tCost\n"]
    for t in s.topology:
        out.append("%s\t%s\t%s\t%s\t%s\n" % (t.destination, t.last_hop, lq_text(t.lq), lq_text(t.nlq),
                                             cost_text(link_cost_fpm(t.lq, t.nlq))))
    return "".join(out) + "\n"


def _t_gateways(s):
    return "Table: Gateways\n" + GATEWAYS_HEADER + "\n\n"


def _t_interfaces(s):
    out = ["Table: Interfaces\nName\tState\tMTU\tWLAN\tSrc-Adress\tMask\tDst-Adress\n"]
    for i in s.iface_list():
        out.append("%s\t%s\t%d\t%s\t%s\t%s\t%s\n" % (i.name, i.state, i.mtu, "Yes" if i.wlan else "No",
                                                     i.address, i.netmask, i.broadcast))
    return "".join(out) + "\n"


def _t_two_hop(s):
    out = ["Table: Neighbors\nIP address\tSYM\tMPR\tMPRS\tWill.\t(2-hop address)+\n"]
    for n in s.neighbors:
        out.append("%s\t%s\t%s\t%s\t%d%s\n" % (n.ip, _yn(n.sym), _yn(n.mpr), _yn(n.mprs), n.willingness,
                                               "".join("\t" + a for a in n.two_hop)))
    return "".join(out) + "\n"


def _t_sgw(s):
    return "Table: Smart Gateway IPv4\n" + SGW_HEADER + "\n\n"


def _t_version(s):
    return "Version: %s\n\n" % s.version


def _t_config(s):
    return ("#\n# Configuration file for %s\n# automatically generated by olsrd-cnf parser v. 0.1.2\n#\n\n"
            "# mrslam olsrd stand-in (no real configuration)\n\n"
            "LinkQualityAlgorithm \"etx_ff\"\n" % s.version)


# bit order = output order (lib/info send_info funcs[])
_NEI, _LIN, _ROU, _HNA, _MID, _TOP, _GAT, _INT, _2HO, _SGW, _VER, _CON = (1 << k for k in range(12))
_TXT_TABLES = [(_NEI, _t_neighbors), (_LIN, _t_links), (_ROU, _t_routes), (_HNA, _t_hna), (_MID, _t_mid),
               (_TOP, _t_topology), (_GAT, _t_gateways), (_INT, _t_interfaces), (_2HO, _t_two_hop),
               (_SGW, _t_sgw), (_VER, _t_version)]
_RUNTIME = _NEI | _LIN | _ROU | _HNA | _MID | _TOP | _GAT | _INT | _2HO | _SGW
_ALL = _RUNTIME | _VER
TXTINFO_COMMANDS = {
    "/all": _ALL, "/runtime": _RUNTIME, "/startup": _VER, "/nei": _NEI, "/lin": _LIN, "/rou": _ROU,
    "/hna": _HNA, "/mid": _MID, "/top": _TOP, "/gat": _GAT, "/int": _INT, "/2ho": _2HO, "/sgw": _SGW,
    "/neighbours": _NEI | _LIN, "/ver": _VER, "/con": _CON,
}
NAMES = {"neighbors": _NEI, "links": _LIN, "routes": _ROU, "hna": _HNA, "mid": _MID, "topology": _TOP,
         "gateways": _GAT, "interfaces": _INT, "two_hop": _2HO, "sgw": _SGW, "version": _VER}


def format_txtinfo(state, what=_ALL):
    """The txtinfo body for a set of tables (bit mask, or an iterable of names from ``NAMES``)."""
    s = coerce_state(state)
    if not isinstance(what, int):
        mask = 0
        for name in what:
            mask |= NAMES[name]
        what = mask
    if what & _ALL:
        return "".join(fn(s) for bit, fn in _TXT_TABLES if what & bit)
    if what & _CON:
        return _t_config(s)
    return ""


# --------------------------------------------------------------------------- request handling

_STATUS_TEXT = {200: "OK", 400: "Bad Request", 403: "Forbidden", 404: "Not Found", 408: "Request Timeout",
                413: "Request Entity Too Large", 500: "Internal Server Error", 503: "Service Unavailable"}


def _isspace(c):
    return c in " \t\n\r\v\f"


def parse_request(raw):
    """lib/info's request sanitising: bytes -> (path, add_headers, status or None).

    ``status`` is 413 for a request that fills the 1024-byte buffer, else None.
    """
    if isinstance(raw, str):
        raw = raw.encode("latin-1", errors="replace")
    if len(raw) >= REQUEST_BUFFER:
        return "", False, 413
    req = raw.decode("latin-1")
    for i, c in enumerate(req):
        if c in "\r\n" or c == "\0":
            req = req[:i]
            break
    req = req.strip(" \t\n\r\v\f")
    add_headers = False
    n = len(req)
    if (n >= 14 and req[:3].upper() == "GET" and _isspace(req[3]) and _isspace(req[n - 9])
            and req[n - 8:n - 1].upper() == "HTTP/1." and req[n - 1] in "01"):
        req = req[4:n - 9]
        add_headers = True
    req = req.rstrip(" \t\n\r\v\f").rstrip("/").lstrip(" \t\n\r\v\f")
    req = _skip_slashes(req)
    low = req.lower()
    if low.startswith("/http/"):
        req, add_headers = req[5:], True
    elif low == "/http":
        req, add_headers = "", True
    elif low.startswith("/plain/"):
        req, add_headers = req[6:], False
    elif low == "/plain":
        req, add_headers = "", False
    return _skip_slashes(req), add_headers, None


def _skip_slashes(r):
    if len(r) >= 2 and r[0] == "/" and r[1] == "/":
        r = "/" + r.lstrip("/")
    return r


def _determine_action(req, commands):
    """Composite exact matching; 0 if any segment is unknown."""
    action, seg = 0, req
    while seg:
        seg = _skip_slashes(seg)
        if not seg:
            break
        tail = seg.find("/", 1)
        cmd, seg = (seg, "") if tail < 0 else (seg[:tail], seg[tail:])
        bits = commands.get(cmd, 0)
        if not bits:
            return 0
        action |= bits
    return action


def _http_headers(server, status, content_type, length, date=None):
    date = date or email.utils.formatdate(usegmt=True)
    return ("HTTP/1.1 %d %s\r\nDate: %s\r\nServer: %s\r\nConnection: close\r\nContent-Type: %s\r\n"
            "Access-Control-Allow-Origin: *\r\nAccess-Control-Allow-Methods: GET, POST, OPTIONS\r\n"
            "Access-Control-Allow-Headers: Accept, Origin, X-Requested-With\r\n"
            "Access-Control-Max-Age: 1728000\r\nContent-Length: %-12d\r\nCache-Control: no-cache\r\n\r\n"
            % (status, _STATUS_TEXT.get(status, "Error"), date, server, content_type, length))


def _reply(body, status, add_headers, server, content_type, error_line, date):
    if status != 200:
        body = "" if add_headers else error_line(status)
    data = body.encode("utf-8")
    if add_headers:
        return _http_headers(server, status, content_type, len(data), date).encode("ascii") + data
    return data


def txtinfo_reply(request, state, date=None, status=None):
    """Bytes txtinfo 0.9.8 would send for one request line (``state``: NodeState or dict).

    ``status`` forces an error status (e.g. 408 after a request timeout).
    """
    path, add_headers, st = parse_request(request)
    status = status or st
    body = ""
    if status is None:
        what = _ALL if path in ("", "/") else _determine_action(path, TXTINFO_COMMANDS)
        if not what:
            status = 404
        else:
            body = format_txtinfo(state, what)
            status = 200 if body else 204
    return _reply(body, status, add_headers, "OLSRD TXTINFO", "text/plain; charset=utf-8",
                  lambda st: "error: %d %s\n" % (st, _STATUS_TEXT.get(st, "Error")), date)


# --------------------------------------------------------------------------- jsoninfo (0.9.8 style)

def _jv(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "%f" % v
    if isinstance(v, str):
        return '"%s"' % v.replace("\\", "\\\\").replace('"', '\\"')
    if isinstance(v, dict):
        return "{" + ",".join('"%s": %s' % (k, _jv(x)) for k, x in v.items()) + "}"
    if isinstance(v, (list, tuple)):
        return "[" + ",".join(_jv(x) for x in v) + "]"
    raise TypeError(type(v))


def _json_cost(cost):
    return float(LINK_COST_BROKEN) if cost >= LINK_COST_BROKEN else cost / 1024.0


def _j_links(s):
    ifname = s.iface_list()[0].name
    out = []
    for ln in s.links:
        sym = ln.lq > 0 and ln.nlq > 0
        out.append({"localIP": ln.local_ip or s.main_ip, "remoteIP": ln.remote_ip,
                    "olsrInterface": ln.interface or ifname, "ifName": ln.interface or ifname,
                    "validityTime": 20000, "symmetryTime": 20000 if sym else 0, "asymmetryTime": 20000,
                    "vtime": 20000, "currentLinkStatus": "SYMMETRIC" if sym else "ASYMMETRIC",
                    "previousLinkStatus": "SYMMETRIC" if sym else "ASYMMETRIC", "hysteresis": 0.0,
                    "pending": False, "lostLinkTime": 0, "helloTime": 0, "lastHelloTime": 0,
                    "seqnoValid": False, "seqno": 0, "lossHelloInterval": 2000, "lossTime": 2000,
                    "lossMultiplier": 65536, "linkCost": _json_cost(link_cost_fpm(ln.lq, ln.nlq)),
                    "linkQuality": float(lq_text(ln.lq)), "neighborLinkQuality": float(lq_text(ln.nlq))})
    return out


def _j_neighbor(n, with_two_hop):
    d = {"ipAddress": n.ip, "symmetric": bool(n.sym), "willingness": n.willingness,
         "isMultiPointRelay": bool(n.mpr), "wasMultiPointRelay": bool(n.mpr),
         "multiPointRelaySelector": bool(n.mprs), "skip": False, "neighbor2nocov": 0, "linkcount": 1}
    if with_two_hop:
        d["twoHopNeighbors"] = list(n.two_hop)
    d["twoHopNeighborCount"] = n.count()
    return d


def _j_routes(s):
    ifname = s.iface_list()[0].name
    return [{"destination": r.destination, "genmask": r.genmask, "gateway": r.gateway, "metric": r.metric,
             "etx": float(r.cost) if r.cost >= ROUTE_COST_BROKEN else r.cost / 1024.0,
             "rtpMetricCost": float(r.cost) if r.cost >= ROUTE_COST_BROKEN else r.cost / 1024.0,
             "networkInterface": r.interface or ifname} for r in s.routes]


def _j_topology(s):
    return [{"lastHopIP": t.last_hop, "pathCost": 0.0, "validityTime": 300000, "refCount": 1, "msgSeq": 0,
             "msgHops": 0, "hops": 0, "ansn": 0, "tcIgnored": 0, "errSeq": 0, "errSeqValid": False,
             "destinationIP": t.destination, "tcEdgeCost": _json_cost(link_cost_fpm(t.lq, t.nlq)),
             "ansnEdge": 0,
             "linkQuality": float(lq_text(t.lq)), "neighborLinkQuality": float(lq_text(t.nlq))}
            for t in s.topology]


_JSON_SECTIONS = [
    ("neighbors", lambda s: [_j_neighbor(n, False) for n in s.neighbors]),
    ("links", _j_links),
    ("routes", _j_routes),
    ("hna", lambda s: [{"destination": h[0].split("/")[0], "genmask": int(h[0].split("/")[1]) if "/" in h[0]
                        else 32, "gateway": h[1] if len(h) > 1 else s.main_ip, "validityTime": 0}
                       for h in s.hna]),
    ("mid", lambda s: [{"main": {"ipAddress": m[0]}, "aliases": [{"ipAddress": a} for a in m[1:]]}
                       for m in s.mid]),
    ("topology", _j_topology),
    ("gateways", lambda s: {"ipv4": [], "ipv6": []}),
    ("interfaces", lambda s: [{"name": i.name, "configured": True, "hostEmulation": False,
                               "hostEmulationAddress": "0.0.0.0",
                               "olsrInterface": {"up": i.state == "UP", "ipv4Address": i.address,
                                                 "ipv4Netmask": i.netmask, "ipv4Broadcast": i.broadcast,
                                                 "mode": "mesh", "mtu": i.mtu, "wireless": bool(i.wlan),
                                                 "name": i.name}} for i in s.iface_list()]),
    ("2hop", lambda s: [_j_neighbor(n, True) for n in s.neighbors]),
    ("sgw", lambda s: {"egress": [], "ipv4": [], "ipv6": []}),
    ("pudPosition", lambda s: {}),
    ("version", lambda s: {"version": s.version, "gitDescriptor": "v0.9.8", "gitSha": "",
                           "releaseVersion": "0.9.8", "sourceHash": ""}),
]
_JBIT = {name: 1 << k for k, (name, _) in enumerate(_JSON_SECTIONS)}
_JRUNTIME = sum(_JBIT[n] for n in ("neighbors", "links", "routes", "hna", "mid", "topology", "gateways",
                                   "interfaces", "2hop", "sgw", "pudPosition"))
JSONINFO_COMMANDS = {"/" + n.lower(): b for n, b in _JBIT.items()}
JSONINFO_COMMANDS.update({"/all": _JRUNTIME | _JBIT["version"], "/runtime": _JRUNTIME,
                          "/startup": _JBIT["version"], "/neighbours": _JBIT["neighbors"] | _JBIT["links"]})


def _json_prefix(s):
    now = int(s.system_time if s.system_time is not None else time.time())
    return '{"pid": %d,"systemTime": %d,"timeSinceStartup": %d,"configurationChecksum": "00000000"' % (
        s.pid, now, s.uptime_ms)


def jsoninfo_reply(request, state, date=None, status=None):
    """Bytes jsoninfo 0.9.8 would send (one JSON object on one line + LF)."""
    path, add_headers, st = parse_request(request)
    status = status or st
    s = coerce_state(state)
    body = ""
    if status is None:
        what = JSONINFO_COMMANDS["/all"] if path in ("", "/") else _determine_action(path, JSONINFO_COMMANDS)
        if not what:
            status = 404
        else:
            parts = [_json_prefix(s)]
            for name, fn in _JSON_SECTIONS:
                if what & _JBIT[name]:
                    parts.append(',"%s": %s' % (name, _jv(fn(s))))
            body = "".join(parts) + "}\n"
            status = 200
    if status != 200 and not add_headers:
        err = '%s,"error": "%d %s"}\n' % (_json_prefix(s), status, _STATUS_TEXT.get(status, "Error"))
        return err.encode()
    return _reply(body, status, add_headers, "OLSRD JSONINFO", "application/vnd.api+json",
                  lambda st: "", date)
