"""Parser for olsrd jsoninfo replies (0.9.8 lib/info and 0.6.6.2).

* 0.9.8: one JSON object on one line, starting with ``pid``/``systemTime``;
  floats printed with ``%f``; a broken link cost is ``4194304.000000`` and a
  broken route cost ``4294967295.000000`` (-> ``math.inf``).
* 0.6.6.2: multi-line, TAB-indented; ``linkCost``/``tcEdgeCost``/
  ``rtpMetricCost`` are integers in olsrd's fixed point (1024 = 1.0,
  4194304 = broken link, 4294967295 = broken route); neighbours use
  ``ipv4Address``/``multiPointRelay``.  Its ``/startup`` reply begins with
  ``{,`` (invalid JSON); that one olsrd bug is repaired before decoding.

Costs are told apart by JSON type: an integer cost is fixed point, a float
cost is already scaled.  HTTP headers (``curl -i``) are stripped first;
``{"error": "404 Not Found"}`` and HTTP error statuses set ``OlsrInfo.error``.
A plain-text ``/olsrd.conf`` reply is returned as ``config_text``.
Raises :class:`~mrslam.olsr.model.OlsrParseError` and nothing else.
"""

import json
import math

from ._common import check_ip, decode, split_http, to_bytes
from .model import (Interface, Link, Neighbor, OlsrInfo, OlsrParseError, Route,
                    TopologyEntry)

__all__ = ["parse_jsoninfo", "OlsrParseError"]

FPM_ONE = 1024                   # olsrd fixed point: 1 << 10
LINK_COST_BROKEN = 1 << 22       # 4194304
ROUTE_COST_BROKEN = 0xFFFFFFFF   # 4294967295
_FLOAT_BROKEN = 4096.0           # no real etx_ff cost reaches this (max ~ 104)
MAX_BYTES = 16 << 20

_KNOWN = {"links", "neighbors", "2hop", "routes", "topology", "hna", "mid", "gateways",
          "interfaces", "version", "config", "plugins", "sgw", "pudPosition", "error"}


def _num(d, key, ctx):
    try:
        v = d[key]
    except (KeyError, TypeError):
        raise OlsrParseError("%s: missing %r" % (ctx, key)) from None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or (isinstance(v, float) and math.isnan(v)):
        raise OlsrParseError("%s: %r is not a number" % (ctx, key))
    return v


def _lq(d, key, ctx):
    v = float(_num(d, key, ctx))
    if not 0.0 <= v <= 1.0:
        raise OlsrParseError("%s: %s=%r out of [0, 1]" % (ctx, key, v))
    return v


def _cost(v, broken_fpm):
    """A jsoninfo cost -> float ETX, inf if broken (int = fixed point, float = scaled)."""
    if isinstance(v, int):
        if v < 0:
            raise OlsrParseError("negative cost %r" % v)
        return math.inf if v >= broken_fpm else v / FPM_ONE
    if not v >= 0.0:
        raise OlsrParseError("bad cost %r" % v)
    return math.inf if v >= _FLOAT_BROKEN else float(v)


def _bool(d, keys, ctx, default=None):
    for k in keys:
        if isinstance(d, dict) and k in d:
            v = d[k]
            if not isinstance(v, bool):
                raise OlsrParseError("%s: %r is not a boolean" % (ctx, k))
            return v
    if default is not None:
        return default
    raise OlsrParseError("%s: missing %r" % (ctx, keys[0]))


def _str(d, key, ctx):
    v = d.get(key) if isinstance(d, dict) else None
    if not isinstance(v, str):
        raise OlsrParseError("%s: missing or non-string %r" % (ctx, key))
    return v


def _list(obj, key):
    v = obj[key]
    if not isinstance(v, list) or not all(isinstance(e, dict) for e in v):
        raise OlsrParseError("%r must be a list of objects" % key)
    return v


def _int(d, key, ctx, default=None):
    if isinstance(d, dict) and key not in d and default is not None:
        return default
    v = _num(d, key, ctx)
    if not isinstance(v, int):
        raise OlsrParseError("%s: %r is not an integer" % (ctx, key))
    return v


def _neighbor(e, ctx):
    ip = e.get("ipAddress", e.get("ipv4Address", e.get("ipv6Address")))
    nb = Neighbor(check_ip(ip, ctx + " address"), _bool(e, ("symmetric",), ctx),
                  _bool(e, ("isMultiPointRelay", "multiPointRelay"), ctx),
                  _bool(e, ("multiPointRelaySelector",), ctx),
                  _int(e, "willingness", ctx), _int(e, "twoHopNeighborCount", ctx, default=-1))
    if nb.two_hop_count == -1:
        nb.two_hop_count = None
    if "twoHopNeighbors" in e:
        th = e["twoHopNeighbors"]
        if not isinstance(th, list):
            raise OlsrParseError("%s: twoHopNeighbors must be a list" % ctx)
        nb.two_hop = [check_ip(a if isinstance(a, str) else None, "2-hop address") for a in th]
    return nb


def parse_jsoninfo(data):
    """Parse one jsoninfo reply into an :class:`~mrslam.olsr.model.OlsrInfo`.

    Raises:
        OlsrParseError: empty, truncated, non-JSON or malformed reply (only this).
    """
    raw = to_bytes(data)
    if len(raw) > MAX_BYTES:
        raise OlsrParseError("jsoninfo reply larger than %d bytes" % MAX_BYTES)
    status, reason, headers, body, _ = split_http(raw)
    info = OlsrInfo(source="jsoninfo", headers=headers, http_status=status)
    if status is not None and status != 200:
        info.error = ("%d %s" % (status, reason)).strip()
        return info
    text = decode(body).strip()
    if not text:
        raise OlsrParseError("empty jsoninfo reply")
    if text.startswith("#"):
        info.config_text = text
        info.tables.add("config")
        return info
    if text.startswith("{,"):                # 0.6.6.2 /startup bug
        text = "{" + text[2:]
    try:
        obj = json.loads(text)
    except (ValueError, RecursionError) as e:
        hint = " (a txtinfo reply? use parse_txtinfo)" if text.startswith(("Table: ", "Version: ")) else ""
        raise OlsrParseError("not valid JSON: %s%s" % (str(e)[:80], hint)) from None
    if not isinstance(obj, dict):
        raise OlsrParseError("jsoninfo reply is not a JSON object")
    if not (_KNOWN & obj.keys()):
        raise OlsrParseError("no jsoninfo sections in reply (keys %s)" % sorted(obj)[:8])
    info.flavour = "0.9.8" if "pid" in obj else "0.6.6.2"
    try:
        _fill(info, obj)
    except RecursionError:
        raise OlsrParseError("JSON nested too deeply") from None
    return info


def _fill(info, obj):
    if "error" in obj:
        info.error = str(obj["error"])[:200]
        return
    if "links" in obj:
        info.tables.add("links")
        for k, e in enumerate(_list(obj, "links")):
            ctx = "links[%d]" % k
            hyst = e.get("hysteresis")
            hyst = float(hyst) if isinstance(hyst, (int, float)) and not isinstance(hyst, bool) else None
            info.links.append(Link(check_ip(e.get("localIP"), ctx + " localIP"),
                                   check_ip(e.get("remoteIP"), ctx + " remoteIP"),
                                   _lq(e, "linkQuality", ctx), _lq(e, "neighborLinkQuality", ctx),
                                   _cost(_num(e, "linkCost", ctx), LINK_COST_BROKEN), hyst))
    by_ip = {}
    if "neighbors" in obj:
        info.tables.add("neighbors")
        for k, e in enumerate(_list(obj, "neighbors")):
            nb = _neighbor(e, "neighbors[%d]" % k)
            info.neighbors.append(nb)
            by_ip[nb.ip] = nb
            if nb.two_hop is not None:
                info.two_hop[nb.ip] = list(nb.two_hop)
    if "2hop" in obj:
        info.tables.add("two_hop")
        for k, e in enumerate(_list(obj, "2hop")):
            rec = _neighbor(e, "2hop[%d]" % k)
            addrs = rec.two_hop or []
            info.two_hop[rec.ip] = list(addrs)
            if rec.ip in by_ip:
                by_ip[rec.ip].two_hop = list(addrs)
            else:
                info.neighbors.append(rec)
                by_ip[rec.ip] = rec
    if "routes" in obj:
        info.tables.add("routes")
        for k, e in enumerate(_list(obj, "routes")):
            ctx = "routes[%d]" % k
            if "etx" in e:
                etx = _cost(_num(e, "etx", ctx), ROUTE_COST_BROKEN)
                if isinstance(e["etx"], float) and e["etx"] >= float(ROUTE_COST_BROKEN):
                    etx = math.inf
            else:
                etx = _cost(_num(e, "rtpMetricCost", ctx), ROUTE_COST_BROKEN)
            genmask = _int(e, "genmask", ctx)
            if not 0 <= genmask <= 128:
                raise OlsrParseError("%s: bad genmask %r" % (ctx, genmask))
            iface = e.get("networkInterface", "")
            info.routes.append(Route(check_ip(e.get("destination"), ctx + " destination"), genmask,
                                     check_ip(e.get("gateway"), ctx + " gateway"),
                                     _int(e, "metric", ctx), etx, iface if isinstance(iface, str) else ""))
    if "topology" in obj:
        info.tables.add("topology")
        for k, e in enumerate(_list(obj, "topology")):
            ctx = "topology[%d]" % k
            info.topology.append(TopologyEntry(
                check_ip(e.get("destinationIP"), ctx + " destinationIP"),
                check_ip(e.get("lastHopIP"), ctx + " lastHopIP"),
                _lq(e, "linkQuality", ctx), _lq(e, "neighborLinkQuality", ctx),
                _cost(_num(e, "tcEdgeCost", ctx), LINK_COST_BROKEN)))
    if "interfaces" in obj:
        info.tables.add("interfaces")
        for k, e in enumerate(_list(obj, "interfaces")):
            name = _str(e, "name", "interfaces[%d]" % k)
            st = e.get("state")
            if not isinstance(st, str):
                oi = e.get("olsrInterface")
                st = ("UP" if oi.get("up") else "DOWN") if isinstance(oi, dict) else "?"
            info.interfaces.append(Interface(name, st))
    for key in ("hna", "mid"):
        if key in obj:
            info.tables.add(key)
            if not isinstance(obj[key], list):
                raise OlsrParseError("%r must be a list" % key)
            getattr(info, key).extend(tuple(str(v) for v in e.values()) if isinstance(e, dict)
                                      else (str(e),) for e in obj[key])
    if "gateways" in obj:
        info.tables.add("gateways")
    if "sgw" in obj:
        info.tables.add("sgw")
    if "pudPosition" in obj:
        info.tables.add("pud_position")
    if "version" in obj:
        v = obj["version"]
        if isinstance(v, dict):
            v = v.get("version")
        if not isinstance(v, str):
            raise OlsrParseError("bad version member")
        info.version = v
        info.tables.add("version")
    if "config" in obj or "plugins" in obj:
        info.tables.add("config")
