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
