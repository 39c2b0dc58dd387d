"""olsrd txtinfo/jsoninfo parsing, polling and an olsrd 0.9.8 stand-in (ROS-free).

Parsing (bytes or str in, :class:`OlsrInfo` out, only :class:`OlsrParseError` raised)::

    info = parse_txtinfo(reply)          # 0.9.8 and 0.6.6.2, HTTP or raw, any tables
    info = parse_jsoninfo(reply)         # 0.9.8 one-line %f JSON, 0.6.6.2 fixed point
    link_table(info)  -> {ip: LinkInfo(lq, nlq, etx, quality_pct, sym)}

Link quality: ``quality_pct = 100 * LQ * NLQ = 100 / ETX`` (0 when the cost
is INFINITE); see :mod:`mrslam.olsr.model`.

Polling::

    client = OlsrClient("127.0.0.1", 2006, plugin="txtinfo", timeout=1.0, max_bytes=256 * 1024)
    info = client.poll()                 # raises only OlsrClientError subclasses
    client.link_table(), client.stale, client.age(), client.next_attempt_time, client.tick()

Stand-in (what the simulator serves)::

    srv = OlsrStandinServer("127.0.1.3", 2006, state_provider)   # state_provider() -> NodeState
    srv.start(); ...; srv.stop()

``NodeState(main_ip, links=[LinkState(remote_ip, lq8, nlq8)], neighbors=[NeighborState(ip, sym,
mpr, mprs, willingness, two_hop)], routes=[RouteState(dest, gateway, metric, cost_fpm)],
topology=[TopologyState(dest, last_hop, lq8, nlq8)])`` with 8-bit LQ values and
fixed-point costs (1024 = 1.0); :class:`mrslam.sim.radio.RadioModel` builds them.
"""

from .model import (Interface, Link, LinkInfo, Neighbor, OlsrInfo, OlsrParseError, Route,
                    TopologyEntry, link_quality_pct, link_table)
from .txtinfo import parse_txtinfo
from .jsoninfo import parse_jsoninfo
from .client import (OlsrBadReply, OlsrClient, OlsrClientError, OlsrConnectError,
                     OlsrRemoteError, OlsrReplyTooLarge, OlsrTimeoutError)
from .server import OlsrStandinServer
from .standin import LinkState, NeighborState, NodeState, RouteState, TopologyState

__all__ = [
    "Interface", "Link", "LinkInfo", "Neighbor", "OlsrInfo", "OlsrParseError", "Route",
    "TopologyEntry", "link_quality_pct", "link_table", "parse_txtinfo", "parse_jsoninfo",
    "OlsrClient", "OlsrClientError", "OlsrConnectError", "OlsrTimeoutError", "OlsrReplyTooLarge",
    "OlsrBadReply", "OlsrRemoteError", "OlsrStandinServer", "NodeState", "LinkState",
    "NeighborState", "RouteState", "TopologyState",
]
