"""olsrd txtinfo/jsoninfo parsing, polling and a txtinfo-compatible stand-in (ROS-free).

See :mod:`mrslam.olsr.model` for the link-quality definition
(``quality_pct = 100 * LQ * NLQ = 100 / ETX``).
"""

from .model import (Interface, Link, LinkInfo, Neighbor, OlsrInfo, OlsrParseError, Route,
                    TopologyEntry, link_quality_pct, link_table)
from .txtinfo import parse_txtinfo
from .jsoninfo import parse_jsoninfo

__all__ = [
    "Interface", "Link", "LinkInfo", "Neighbor", "OlsrInfo", "OlsrParseError", "Route",
    "TopologyEntry", "link_quality_pct", "link_table", "parse_txtinfo", "parse_jsoninfo",
]

from .client import (OlsrBadReply, OlsrClient, OlsrClientError, OlsrConnectError,  # noqa: E402
                     OlsrRemoteError, OlsrReplyTooLarge, OlsrTimeoutError)
from .server import OlsrStandinServer  # noqa: E402
from .standin import NodeState, LinkState, NeighborState, RouteState, TopologyState  # noqa: E402

__all__ += [
    "OlsrClient", "OlsrClientError", "OlsrConnectError", "OlsrTimeoutError", "OlsrReplyTooLarge",
    "OlsrBadReply", "OlsrRemoteError", "OlsrStandinServer", "NodeState", "LinkState", "NeighborState",
    "RouteState", "TopologyState",
]
