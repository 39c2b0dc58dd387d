"""Typed results of the olsrd txtinfo/jsoninfo parsers and the link-quality definition.

Link quality (the one definition used everywhere in mrslam)
-----------------------------------------------------------
olsrd's etx_ff metric keeps, per link, two delivery ratios in [0, 1]:

* ``lq``  -- the fraction of the neighbour's HELLOs that *we* received
  (the neighbour -> us direction);
* ``nlq`` -- the fraction of *our* HELLOs that the neighbour received, as it
  reports in its HELLOs (the us -> neighbour direction).

The expected transmission count is ``etx = 1 / (lq * nlq)`` (olsrd prints it
as ``Cost``).  mrslam's link quality in percent is::

    quality_pct = 100 * lq * nlq        (= 100 / etx)

so loss in *either* direction lowers it, and symmetric 30 % loss gives
``100 * 0.7 * 0.7 = 49 %``, not 70 %.  A link whose cost olsrd reports as
``INFINITE`` (lq or nlq below 25/255, or a broken jsoninfo cost) has
``etx = inf`` and ``quality_pct = 0``.  The value is clamped to [0, 100].
When a neighbour has several links (several interfaces), the best one
(highest quality, then lowest etx) represents it (:func:`link_table`).
"""

import math
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple

__all__ = [
    "OlsrParseError", "Link", "Neighbor", "Route", "TopologyEntry", "Interface",
    "OlsrInfo", "LinkInfo", "link_quality_pct", "link_table",
]


class OlsrParseError(ValueError):
    """A reply is not (or not only) valid olsrd txtinfo/jsoninfo output.

    The parsers raise only this for bad input (never IndexError, KeyError,
    UnicodeDecodeError, json.JSONDecodeError, ...).
    """


def link_quality_pct(lq, nlq, cost=None):
    """``100 * lq * nlq`` clamped to [0, 100]; 0 when ``cost`` is infinite (INFINITE)."""
    if cost is not None and math.isinf(cost):
        return 0.0
    if not (math.isfinite(lq) and math.isfinite(nlq)):
        return 0.0
    return max(0.0, min(100.0, 100.0 * lq * nlq))


@dataclass
class Link:
    """One row of txtinfo ``Table: Links`` / jsoninfo ``links[]``."""

    local_ip: str
    remote_ip: str
    lq: float                 # [0, 1], remote -> local delivery ratio
    nlq: float                # [0, 1], local -> remote delivery ratio
    cost: float               # ETX as olsrd reports it; math.inf for INFINITE/broken
    hyst: Optional[float] = 0.0

    @property
    def etx(self):
        return self.cost

    @property
    def infinite(self):
        return math.isinf(self.cost)

    @property
    def quality_pct(self):
        return link_quality_pct(self.lq, self.nlq, self.cost)


@dataclass
class Neighbor:
    """One row of ``Table: Neighbors`` (1-hop), merged with the 2-hop table if present."""

    ip: str
    sym: bool
    mpr: bool
    mprs: bool
    willingness: int
    two_hop_count: Optional[int] = None
    two_hop: Optional[List[str]] = None     # from the 2-hop table / jsoninfo twoHopNeighbors


@dataclass
class Route:
    """One row of ``Table: Routes`` / jsoninfo ``routes[]``."""

    destination: str          # address without the prefix length
    genmask: int              # prefix length (32 for a host route)
    gateway: str
    metric: int               # hop count
    etx: float                # math.inf for INFINITE / broken
    interface: str


@dataclass
class TopologyEntry:
    """One row of ``Table: Topology`` / jsoninfo ``topology[]``."""

    destination: str
    last_hop: str
    lq: float
    nlq: float
    cost: float               # math.inf for INFINITE / broken


@dataclass
class Interface:
    """One row of ``Table: Interfaces`` (fields as printed)."""

    name: str
    state: str
    fields: Tuple[str, ...] = ()


@dataclass
class OlsrInfo:
    """Everything a txtinfo/jsoninfo reply contained.

    ``tables`` names the tables the reply carried ("links", "neighbors",
    "two_hop", "routes", "topology", "hna", "mid", "gateways", "sgw",
    "interfaces", "version", "config"), so an empty list can be told from a
    table that was not requested.  ``error`` is set (e.g. ``"404 Not Found"``)
    when olsrd answered with an error line, an HTTP error status or a JSON
    ``error`` member; the other fields are then empty.
    """

    source: str = "txtinfo"                      # "txtinfo" or "jsoninfo"
    links: List[Link] = field(default_factory=list)
    neighbors: List[Neighbor] = field(default_factory=list)
    routes: List[Route] = field(default_factory=list)
    topology: List[TopologyEntry] = field(default_factory=list)
    two_hop: Dict[str, List[str]] = field(default_factory=dict)
    interfaces: List[Interface] = field(default_factory=list)
    hna: List[Tuple[str, ...]] = field(default_factory=list)
    mid: List[Tuple[str, ...]] = field(default_factory=list)
    gateways: List[Tuple[str, ...]] = field(default_factory=list)
    version: Optional[str] = None
    error: Optional[str] = None
    http_status: Optional[int] = None
    headers: Dict[str, str] = field(default_factory=dict)
    tables: set = field(default_factory=set)
    flavour: Optional[str] = None               # "0.9.8" (lib/info) or "0.6.6.2" (old code), if known
    config_text: Optional[str] = None           # /con (txtinfo) or /olsrd.conf dump

    def neighbor(self, ip):
        for n in self.neighbors:
            if n.ip == ip:
                return n
        return None

    def link_table(self):
        return link_table(self)


@dataclass(frozen=True)
class LinkInfo:
    """Best link to one neighbour (see the module docstring for quality_pct)."""

    lq: float
    nlq: float
    etx: float
    quality_pct: float
    sym: Optional[bool]        # neighbour SYM flag; None if the reply had no neighbours table


def link_table(result):
    """``{remote_ip: LinkInfo}`` from a parsed reply, best link per neighbour IP.

    ``sym`` comes from the neighbours table (``None`` if the reply had none;
    a neighbour missing from a present table counts as not symmetric).
    """
    best = {}
    for ln in result.links:
        key = (ln.quality_pct, -ln.cost if not math.isinf(ln.cost) else -math.inf)
        cur = best.get(ln.remote_ip)
        if cur is None or key > cur[0]:
            best[ln.remote_ip] = (key, ln)
    have_nei = "neighbors" in result.tables or "two_hop" in result.tables
    syms = {n.ip: n.sym for n in result.neighbors}
    out = {}
    for ip, (_, ln) in best.items():
        sym = syms.get(ip, False) if have_nei else None
        out[ip] = LinkInfo(ln.lq, ln.nlq, ln.cost, ln.quality_pct, sym)
    return out
