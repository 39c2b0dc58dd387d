"""Parser for olsrd txtinfo replies (0.9.8 lib/info and the old 0.6.x-0.9.0.x plugin).

Accepted input (bytes or str), as real daemons print it:

* with or without an HTTP preamble: 0.9.8's CRLF ``HTTP/1.1 200 OK`` headers
  (``GET /x HTTP/1.x`` requests or the ``/http`` prefix) or 0.6.6.2's fixed
  LF ``HTTP/1.0 200 OK`` / ``Content-type: text/plain`` preamble; an HTTP
  error status with an empty body (``HTTP/1.1 404 Not Found``);
* CRLF or LF line ends, tables in any order and any combination (``/all``,
  ``/lin``, ``/nei``, composites such as ``/lin/nei``), the trailing TABs of
  0.6.6.2 Links rows and of all Routes rows, ``INFINITE`` costs;
* both Neighbors tables (1-hop with ``2-hop count`` / ``2 Hop Neighbors``,
  and the 2-hop table: 0.9.8 ``(2-hop address)+`` and 0.6.6.2's two-line
  header whose rows can run together when a neighbour has no 2-hop address);
* Topology, HNA, MID, Interfaces, the fixed-width Gateways / Smart Gateway
  tables, ``Version:`` lines, ``/con`` configuration dumps, and error lines
  (``error: 404 Not Found``, ``error: 403 Forbidden``) -> ``OlsrInfo.error``.

Anything else raises :class:`~mrslam.olsr.model.OlsrParseError` (and only
that): empty replies (0.6.6.2 closes a denied connection with 0 bytes),
text outside a table, rows with the wrong field count, bad addresses or
numbers, truncated HTTP bodies.  See :mod:`mrslam.olsr.model` for the
link-quality definition.
"""

import math
import re

from ._common import check_ip, decode, split_http, split_prefix, to_bytes
from .model import (Interface, Link, Neighbor, OlsrInfo, OlsrParseError, Route,
                    TopologyEntry)

__all__ = ["parse_txtinfo", "OlsrParseError"]

_NUM3 = re.compile(r"^\d{1,10}\.\d{3}$")        # LQ / NLQ / Cost / ETX: always 3 decimals
_HYST = re.compile(r"^\d{1,10}\.\d{2,3}$")      # 0.000 (0.9.8) or 0.00 (0.6.6.2)
_INT = re.compile(r"^\d{1,10}$")
_YESNO = {"YES": True, "NO": False}
MAX_LINES = 200000


def _lq(s, what):
    if not _NUM3.match(s):
        raise OlsrParseError("bad %s %r" % (what, s[:20]))
    v = float(s)
    if v > 1.0:
        raise OlsrParseError("%s %r out of [0, 1]" % (what, s))
    return v


def _cost(s, what="cost"):
    if s == "INFINITE":
        return math.inf
    if not _NUM3.match(s):
        raise OlsrParseError("bad %s %r" % (what, s[:20]))
    return float(s)


def _int(s, what):
    if not _INT.match(s):
        raise OlsrParseError("bad %s %r" % (what, s[:20]))
    return int(s)


def _yesno(s, what):
    try:
        return _YESNO[s]
    except KeyError:
        raise OlsrParseError("bad %s flag %r (want YES/NO)" % (what, s[:20])) from None


def _fields(line):
    f = line.split("\t")
    while f and f[-1] == "":
        f.pop()
    return f


def _classify(name, header):
    """Table name + header line -> (kind, flavour hint)."""
    h = header.split("\t")
    if name == "Links":
        if h[:2] != ["Local IP", "Remote IP"]:
            raise OlsrParseError("unexpected Links header %r" % header[:60])
        return "links", None
    if name == "Neighbors":
        if h[:2] != ["IP address", "SYM"]:
            raise OlsrParseError("unexpected Neighbors header %r" % header[:60])
        last = h[-1]
        if last == "2-hop count":
            return "neighbors", "0.9.8"
        if last == "2 Hop Neighbors":
            return "neighbors", "0.6.6.2"
        if last == "(2-hop address)+":
            return "two_hop", "0.9.8"
        if h == ["IP address", "SYM", "MPR", "MPRS", "Will."]:
            return "two_hop_old", "0.6.6.2"
        raise OlsrParseError("unexpected Neighbors header %r" % header[:60])
    if name == "Routes":
        if h[:2] != ["Destination", "Gateway IP"]:
            raise OlsrParseError("unexpected Routes header %r" % header[:60])
        return "routes", None
    if name == "Topology":
        if h[:2] != ["Dest. IP", "Last hop IP"]:
            raise OlsrParseError("unexpected Topology header %r" % header[:60])
        return "topology", None
    simple = {"HNA": "hna", "MID": "mid", "Interfaces": "interfaces", "Gateways": "gateways"}
    if name in simple:
        return simple[name], None
    if name.startswith("Smart Gateway"):
        return "sgw", None
    return "other", None


def parse_txtinfo(data):
    """Parse one txtinfo reply into an :class:`~mrslam.olsr.model.OlsrInfo`.

    Raises:
        OlsrParseError: empty, truncated or malformed reply (only this).
    """
    raw = to_bytes(data)
    status, reason, headers, body, hint = split_http(raw)
    info = OlsrInfo(source="txtinfo", headers=headers, http_status=status)
    if status is not None:
        info.flavour = hint
        if status != 200:
            info.error = ("%d %s" % (status, reason)).strip()
            return info
    text = decode(body)
    if not text.strip():
        raise OlsrParseError("empty txtinfo reply")
    lines = text.split("\n")
    if len(lines) > MAX_LINES:
        raise OlsrParseError("reply has more than %d lines" % MAX_LINES)
    lines = [ln[:-1] if ln.endswith("\r") else ln for ln in lines]

    first = next(ln for ln in lines if ln.strip())
    if first.startswith("#"):
        return _parse_config_dump(info, text)

    by_ip = {}
    two_hop_rows = []          # (Neighbor-like record, [2-hop addresses]) from 2-hop tables
    kind = None
    i, n = 0, len(lines)
    while i < n:
        line = lines[i]
        i += 1
        if line.startswith("Table: "):
            if i >= n:
                raise OlsrParseError("truncated: table %r without header" % line[7:40])
            kind, fl = _classify(line[7:].strip(), lines[i])
            i += 1
            if fl and info.flavour is None:
                info.flavour = fl
            if kind == "two_hop_old":
                if i < n and lines[i].strip() == "2hop interface adrress":
                    i += 1
                block = []
                while i < n and lines[i] != "" and not lines[i].startswith(("Table: ", "Version: ")):
                    block.append(lines[i])
                    i += 1
                two_hop_rows.extend(_parse_two_hop_old("\t".join(block)))
                info.tables.add("two_hop")
                kind = None
            else:
                info.tables.add(kind)
            continue
        if line.startswith("Version: "):
            info.version = line[len("Version: "):].strip()
            info.tables.add("version")
            if info.flavour is None:
                info.flavour = "0.6.6.2" if "-  0." in info.version else "0.9.8"
            kind = None
            continue
        if line.strip() == "":
            kind = None
            continue
        if kind is None:
            if line.startswith("error: "):
                info.error = line[len("error: "):].strip()
                continue
            hint = " (a jsoninfo reply? use parse_jsoninfo)" if line.lstrip().startswith("{") else ""
            raise OlsrParseError("line %d: text outside a table: %r%s" % (i, line[:60], hint))
        _parse_row(info, kind, line, by_ip, two_hop_rows)

    for rec, addrs in two_hop_rows:
        info.two_hop[rec.ip] = list(addrs)
        nb = by_ip.get(rec.ip)
        if nb is None:
            rec.two_hop = list(addrs)
            rec.two_hop_count = len(addrs)
            info.neighbors.append(rec)
            by_ip[rec.ip] = rec
        else:
            nb.two_hop = list(addrs)
    if info.error is None and not info.tables:
        raise OlsrParseError("no txtinfo tables in reply")
    return info


def _parse_row(info, kind, line, by_ip, two_hop_rows):
    f = _fields(line)
    if kind == "links":
        if len(f) != 6:
            raise OlsrParseError("Links row needs 6 fields, got %d: %r" % (len(f), line[:80]))
        hyst = float(f[2]) if _HYST.match(f[2]) else None
        if hyst is None and not _INT.match(f[2].replace(".", "", 1)):
            raise OlsrParseError("bad Hyst./VTime %r" % f[2][:20])
        if info.flavour is None and f[2] in ("0.00", "0.000"):
            info.flavour = "0.6.6.2" if f[2] == "0.00" else "0.9.8"
        info.links.append(Link(check_ip(f[0], "local IP"), check_ip(f[1], "remote IP"),
                               _lq(f[3], "LQ"), _lq(f[4], "NLQ"), _cost(f[5]), hyst))
    elif kind == "neighbors":
        if len(f) != 6:
            raise OlsrParseError("Neighbors row needs 6 fields, got %d: %r" % (len(f), line[:80]))
        nb = Neighbor(check_ip(f[0]), _yesno(f[1], "SYM"), _yesno(f[2], "MPR"),
                      _yesno(f[3], "MPRS"), _int(f[4], "willingness"), _int(f[5], "2-hop count"))
        info.neighbors.append(nb)
        by_ip[nb.ip] = nb
    elif kind == "two_hop":
        if len(f) < 5:
            raise OlsrParseError("2-hop row needs >= 5 fields, got %d: %r" % (len(f), line[:80]))
        rec = Neighbor(check_ip(f[0]), _yesno(f[1], "SYM"), _yesno(f[2], "MPR"),
                       _yesno(f[3], "MPRS"), _int(f[4], "willingness"))
        two_hop_rows.append((rec, [check_ip(a, "2-hop address") for a in f[5:]]))
    elif kind == "routes":
        if len(f) != 5:
            raise OlsrParseError("Routes row needs 5 fields, got %d: %r" % (len(f), line[:80]))
        dest, plen = split_prefix(f[0])
        if not f[4]:
            raise OlsrParseError("Routes row without interface: %r" % line[:80])
        info.routes.append(Route(dest, plen, check_ip(f[1], "gateway"), _int(f[2], "metric"),
                                 _cost(f[3], "ETX"), f[4]))
    elif kind == "topology":
        if len(f) not in (5, 6):          # 6 with PlParam vtime
            raise OlsrParseError("Topology row needs 5 fields, got %d: %r" % (len(f), line[:80]))
        info.topology.append(TopologyEntry(check_ip(f[0], "destination"), check_ip(f[1], "last hop"),
                                           _lq(f[2], "LQ"), _lq(f[3], "NLQ"), _cost(f[4])))
    elif kind == "interfaces":
        if len(f) < 2:
            raise OlsrParseError("Interfaces row too short: %r" % line[:80])
        info.interfaces.append(Interface(f[0], f[1], tuple(f[2:])))
    elif kind in ("hna", "mid"):
        if len(f) < 1:
            raise OlsrParseError("%s row empty" % kind)
        check_ip(f[0].split("/")[0])
        getattr(info, kind).append(tuple(f))
    elif kind in ("gateways", "sgw"):
        info.gateways.append(tuple(line.split()))
    # kind == "other": rows of tables we do not interpret are skipped


def _parse_two_hop_old(blob):
    """0.6.6.2 2-hop rows as a token stream: IP YES/NO YES/NO YES/NO will [2-hop IP ...]."""
    tok = [t for t in re.split(r"[\t\n]", blob) if t.strip()]
    out, cur, j = [], None, 0
    while j < len(tok):
        if (j + 4 < len(tok) and tok[j + 1] in _YESNO and tok[j + 2] in _YESNO
                and tok[j + 3] in _YESNO and _INT.match(tok[j + 4])):
            cur = (Neighbor(check_ip(tok[j]), _YESNO[tok[j + 1]], _YESNO[tok[j + 2]],
                            _YESNO[tok[j + 3]], int(tok[j + 4])), [])
            out.append(cur)
            j += 5
        else:
            if cur is None:
                raise OlsrParseError("2-hop table: unexpected %r" % tok[j][:40])
            cur[1].append(check_ip(tok[j], "2-hop address"))
            j += 1
    return out


def _parse_config_dump(info, text):
    info.config_text = text
    info.tables.add("config")
    m = re.search(r"^# Configuration file for (olsr\.org - .*)$", text, re.M)
    if m:
        info.version = m.group(1).strip()
        info.flavour = info.flavour or ("0.6.6.2" if "-  0." in info.version else "0.9.8")
    return info
