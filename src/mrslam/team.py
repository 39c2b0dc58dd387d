"""The robot table (seed section 3.3, Table 3.2) and each teammate's link state.

ROS-free: the ``robot_table`` node feeds :class:`TeamState` with the link
table polled from olsrd and publishes what it returns.

Robot table file (``config/robots.yaml``)::

    robots:
      - {prefix: robot_0, ip: 127.0.1.1, radius: 0.25}
      - {prefix: robot_1, ip: 127.0.1.2, radius: 0.25}

``prefix`` is the robot's namespace and frame prefix, ``ip`` its IPv4 address
on the mesh, ``radius`` its body radius [m]; other keys are kept in
``RobotEntry.extra``.

States (seed Table 3.2): -1 for the robot itself, 1 for a teammate whose link
quality is at or above ``quality_threshold`` [%], 0 otherwise (link low or
missing). A hysteresis band keeps a link hovering at the threshold from
flapping: state 0 -> 1 at ``q >= threshold``, 1 -> 0 at
``q < threshold - hysteresis``.

Discovery and departure: a teammate is *discovered* when its IP first appears
in olsrd's link/neighbour tables. It is *departed* when it has been in state 0
(absent, or present below the threshold) for ``hold_time`` seconds. A departed
teammate is discovered again only when its link reaches the threshold, so a
weak link on the edge of range does not create and destroy its topics over and
over. IPs not in the table are ignored and reported once.
"""

import difflib
import ipaddress
import logging
import math
import re
from dataclasses import dataclass, field

import yaml

log = logging.getLogger("rosout")

SELF = -1
LOW_LINK = 0
GOOD_LINK = 1

_NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_FIELDS = ("prefix", "ip", "radius")       # the keys the team layer reads; others go to extra
_REQUIRED = {"prefix": "a ROS name like robot_0", "ip": "an IPv4 address"}


class RobotTableError(ValueError):
    """The robot table file is missing or malformed (message names file and field)."""


@dataclass
class RobotEntry:
    prefix: str
    ip: str
    radius: float = 0.25
    extra: dict = field(default_factory=dict)


def load_robot_table(path):
    """Read and validate a robot table YAML file; returns a RobotTable (a list of RobotEntry)."""
    try:
        with open(path) as f:
            doc = yaml.safe_load(f)
    except OSError as e:
        raise RobotTableError("cannot read robot table %s: %s" % (path, e.strerror)) from e
    except yaml.YAMLError as e:
        raise RobotTableError("robot table %s is not valid YAML: %s" % (path, e)) from e
    return parse_robot_table(doc, path)


class RobotTable(list):
    """The list of RobotEntry of one table, remembering the file (``source``) it came from."""

    def __init__(self, entries=(), source="<robot table>"):
        super().__init__(entries)
        self.source = source


def parse_robot_table(doc, source="<robot table>"):
    """Validate an already-parsed robot table document; returns a RobotTable (a list)."""
    if not isinstance(doc, dict) or not isinstance(doc.get("robots"), list) or not doc["robots"]:
        raise RobotTableError("%s: expected a non-empty list under 'robots'" % source)
    entries, prefixes, ips = [], set(), set()
    for i, item in enumerate(doc["robots"]):
        where = "%s: robots[%d]" % (source, i)
        if not isinstance(item, dict):
            raise RobotTableError("%s: expected a mapping with prefix and ip" % where)
        for name, what in _REQUIRED.items():
            if name not in item:
                raise RobotTableError("%s has no %r (%s)" % (where, name, _unknown_keys_hint(item, name, what)))
        prefix, ip = item.get("prefix"), item.get("ip")
        if not isinstance(prefix, str) or not _NAME_RE.match(prefix):
            raise RobotTableError("%s: field 'prefix' must be a ROS name like robot_0, got %r"
                                  % (where, prefix))
        try:
            ip = str(ipaddress.IPv4Address(str(ip)))
        except ValueError as e:
            raise RobotTableError("%s: field 'ip' is not an IPv4 address: %r" % (where, ip)) from e
        try:
            radius = float(item.get("radius", 0.25))
        except (TypeError, ValueError) as e:
            raise RobotTableError("%s: field 'radius' must be a number" % where) from e
        if not (math.isfinite(radius) and radius > 0):
            raise RobotTableError("%s: field 'radius' must be > 0 m, got %r" % (where, radius))
        if prefix in prefixes:
            raise RobotTableError("%s: duplicate prefix %s" % (where, prefix))
        if ip in ips:
            raise RobotTableError("%s: duplicate ip %s" % (where, ip))
        prefixes.add(prefix)
        ips.add(ip)
        extra = {k: v for k, v in item.items() if k not in ("prefix", "ip", "radius")}
        entries.append(RobotEntry(prefix, ip, radius, extra))
    return RobotTable(entries, source)


def _unknown_keys_hint(item, missing, what):
    """Why a table entry may lack the field `missing`: its keys that are no known field, each with
    the field it may be a typo of (extra keys are allowed, so they are named only here)."""
    unknown = [k for k in item if k not in _FIELDS]
    hints = []
    for k in unknown:
        close = difflib.get_close_matches(str(k).lower(), _FIELDS, n=1)
        hints.append((close == [missing], "unknown key %r%s" % (k, ": did you mean %r?" % close[0] if close else "")))
    if any(likely for likely, _ in hints):       # a typo of the missing field: name just those keys
        hints = [h for h in hints if h[0]]
    return "; ".join(h for _, h in hints) if hints else "expected %s" % what


def find_self(entries, self_prefix="", self_ip=""):
    """The entry that is this robot, by prefix and/or by IP.

    With both given they must name the same entry: a ``self_ip`` that is not the
    table's address for ``self_prefix`` (say a real robot's 10.234.100.20 against
    the default loopback table) is an error, as is a ``self_ip`` the table does not
    list. Every error names the table's file (a RobotTable's ``source``).
    """
    source = getattr(entries, "source", "<robot table>")
    listed = ", ".join("%s %s" % (e.prefix, e.ip) for e in entries)
    self_prefix = self_prefix or ""
    self_ip = str(self_ip or "").strip()
    if self_ip:
        try:
            self_ip = str(ipaddress.IPv4Address(self_ip))
        except ValueError:
            raise RobotTableError("self_ip %r is not an IPv4 address (robots_file %s)"
                                  % (self_ip, source)) from None
    by_prefix = next((e for e in entries if e.prefix == self_prefix), None) if self_prefix else None
    by_ip = next((e for e in entries if e.ip == self_ip), None) if self_ip else None
    if not self_prefix and not self_ip:
        raise RobotTableError("neither self_prefix nor self_ip is set, so this robot cannot be "
                              "found in the robot table (robots_file %s: %s)" % (source, listed))
    if self_prefix and by_prefix is None:
        raise RobotTableError("this robot (prefix %r) is not in the robot table (robots_file %s: %s)"
                              % (self_prefix, source, listed))
    if by_prefix is not None and self_ip and by_ip is not by_prefix:
        raise RobotTableError(
            "self_ip %s disagrees with the robot table: robots_file %s gives %s the ip %s and %s "
            "(pass the robots_file that lists this network's addresses, or the matching self_ip)"
            % (self_ip, source, self_prefix, by_prefix.ip,
               "lists no robot at %s" % self_ip if by_ip is None else "%s to %s" % (self_ip, by_ip.prefix)))
    if self_ip and by_ip is None:
        raise RobotTableError("self_ip %s is not in the robot table (robots_file %s: %s)"
                              % (self_ip, source, listed))
    return by_prefix if by_prefix is not None else by_ip


@dataclass
class Link:
    """What olsrd says about the link to one neighbour IP."""
    quality: float          # [%] 0..100
    lq: float = 0.0
    nlq: float = 0.0
    etx: float = math.inf


@dataclass
class MateState:
    entry: RobotEntry
    state: int = LOW_LINK
    discovered: bool = False
    link: Link = field(default_factory=lambda: Link(0.0))
    last_seen: float = -math.inf     # last time present in olsrd's tables [s]
    low_since: float = -math.inf     # since when continuously in state 0 [s]


@dataclass
class Event:
    kind: str                # "discovered", "state", "departed"
    prefix: str
    state: int


class TeamState:
    """Per-teammate link state machine: threshold, hysteresis, hold time, unknown IPs."""

    def __init__(self, entries, self_entry, quality_threshold=80.0, hysteresis=5.0,
                 hold_time=10.0):
        if not 0 < quality_threshold <= 100:
            raise ValueError("quality_threshold must be in (0, 100] %%, got %r" % quality_threshold)
        if not 0 <= hysteresis < quality_threshold:
            raise ValueError("hysteresis must be in [0, quality_threshold), got %r" % hysteresis)
        if hold_time < 0:
            raise ValueError("hold_time must be >= 0 s, got %r" % hold_time)
        self.self_entry = self_entry
        self.threshold = float(quality_threshold)
        self.hysteresis = float(hysteresis)
        self.hold_time = float(hold_time)
        self.mates = {e.ip: MateState(e) for e in entries if e.prefix != self_entry.prefix}
        self._unknown_reported = set()

    def update(self, now, links):
        """Feed one poll result.

        Args:
            now: time [s].
            links: {ip: Link} of neighbours olsrd currently lists (an empty dict
                when the table is empty, stale or unavailable).
        Returns:
            list of Event, in a stable order (table order).
        """
        events = []
        for ip in links:
            if ip not in self.mates and ip != self.self_entry.ip and ip not in self._unknown_reported:
                self._unknown_reported.add(ip)
                log.warning("robot table: ignoring neighbour %s, it is not in the robot table", ip)
        for ip, m in self.mates.items():
            if now < m.low_since:   # the clock jumped back (a bag restarted): restart the hold time
                m.low_since = now
            link = links.get(ip)
            q = link.quality if link is not None else 0.0
            if link is not None:
                m.last_seen = now
                m.link = link
            else:
                m.link = Link(0.0)
            if not m.discovered:
                if link is not None and (m.low_since == -math.inf or q >= self.threshold):
                    m.discovered = True
                    m.state = LOW_LINK
                    m.low_since = now
                    events.append(Event("discovered", m.entry.prefix, m.state))
                else:
                    continue
            new_state = m.state
            if m.state == GOOD_LINK and q < self.threshold - self.hysteresis:
                new_state = LOW_LINK
            elif m.state == LOW_LINK and q >= self.threshold:
                new_state = GOOD_LINK
            if new_state != m.state:
                m.state = new_state
                if new_state == LOW_LINK:
                    m.low_since = now
                events.append(Event("state", m.entry.prefix, new_state))
            if m.state == LOW_LINK and now - m.low_since >= self.hold_time:
                m.discovered = False
                events.append(Event("departed", m.entry.prefix, LOW_LINK))
        return events

    def snapshot(self):
        """[(entry, state, discovered, link, last_seen)] with self first, then table order."""
        rows = [(self.self_entry, SELF, True, Link(100.0, 1.0, 1.0, 1.0), None)]
        for m in self.mates.values():
            rows.append((m.entry, m.state, m.discovered, m.link,
                         None if m.last_seen == -math.inf else m.last_seen))
        return rows

    def active(self):
        """Prefixes of discovered teammates in state 1 (good link)."""
        return [m.entry.prefix for m in self.mates.values() if m.discovered and m.state == GOOD_LINK]

    def discovered(self):
        return [m.entry.prefix for m in self.mates.values() if m.discovered]

    def describe(self):
        """The table in readable English, as logged on change."""
        parts = ["%s (self, %s)" % (self.self_entry.prefix, self.self_entry.ip)]
        for m in self.mates.values():
            if not m.discovered:
                parts.append("%s not discovered" % m.entry.prefix)
            else:
                parts.append("%s state %d (%.0f%%)" % (m.entry.prefix, m.state, m.link.quality))
        neighbours = sum(1 for m in self.mates.values() if m.link.quality > 0)
        return "Robots: %s. Neighbours: %d Active: %d" % (", ".join(parts), neighbours,
                                                          len(self.active()))
