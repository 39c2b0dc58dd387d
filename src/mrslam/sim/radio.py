"""Radio model for the simulator: path loss through walls -> olsrd-like etx_ff link tables.

Physics (static, per unordered pair of robots; :func:`link_probability`)
-----------------------------------------------------------------------
Log-distance path loss plus a fixed loss per wall crossed::

    rx_dbm = tx_power_dbm - ref_loss_db
             - 10 * path_loss_exponent * log10(max(d, ref_distance) / ref_distance)
             - wall_loss_db * walls
    pdr    = 1 / (1 + exp(-(rx_dbm - sensitivity_dbm) / transition_db))

``pdr`` (HELLO delivery ratio, in [0, 1]) is 0 beyond ``max_range`` and when
it falls below ``min_pdr``, and 1 above ``1 - min_pdr`` (so close robots get
olsrd's ``1.000``).  It is monotonic non-increasing in the distance
and in the number of walls.  ``walls`` is the number of separate runs of
occupied cells (grid value >= ``occupied_threshold``; unknown -1 and cells
outside the grid count as free) met when sampling the segment between the
two robots every ``sample_step`` metres (default half a cell), vectorised
with numpy (:func:`count_walls`).

olsrd emulation (dynamic; :class:`RadioModel`)
----------------------------------------------
Every robot sends a HELLO every ``hello_interval`` s (with a fixed random
phase).  A receiver gets it with probability ``pdr`` (``rng`` given) or, in
expectation mode (``rng=None``, deterministic), as a fractional reception of
weight ``pdr``.  Per directed link the etx_ff state of olsrd 0.9.8 is kept:
a window of ``lq_window`` one-second slots of received/total counts (quick
start: 4 slots, totals pre-set to 3), ``total`` counts HELLOs by sequence
gap, and ``missed`` HELLO intervals scale the received count down linearly
so a silent neighbour's LQ decays to 0 in about 30 s.  LQ is the 8-bit value
``int(255 * received / total)`` recomputed every second; NLQ is the LQ the
neighbour announced for us in its last HELLO that we received (so it
freezes when we stop hearing it, as in the README captures).  A neighbour is
SYM while we heard it within ``neighbor_hold_time`` and its last HELLO
listed us; the link and neighbour rows disappear ``link_hold_time`` s after
the last HELLO heard.  Routes are shortest ETX paths over all robots'
symmetric finite-cost links (TC propagation delays are not modelled), MPRs
are chosen greedily (RFC 3626 heuristic), the topology table lists every
symmetric link of the robots reachable from the node.

:meth:`RadioModel.node_state` returns a :class:`mrslam.olsr.standin.NodeState`
that :class:`mrslam.olsr.server.OlsrStandinServer` prints as olsrd would.
"""

import heapq
import math
import threading
from dataclasses import dataclass

import numpy as np

from mrslam.olsr.standin import (LINK_COST_BROKEN, LinkState, NeighborState, NodeState, RouteState,
                                 TopologyState, InterfaceState, link_cost_fpm)

__all__ = ["RadioParams", "RadioModel", "link_probability", "count_walls", "pair_quality"]


@dataclass
class RadioParams:
    """Radio model parameters (defaults: 2.4 GHz indoor-ish, olsrd 0.9.8 defaults)."""

    tx_power_dbm: float = 15.0        # transmit power incl. antenna gains [dBm]
    ref_loss_db: float = 40.0         # path loss at ref_distance [dB] (2.4 GHz free space at 1 m)
    ref_distance: float = 1.0         # [m]
    path_loss_exponent: float = 3.0   # 2 = free space, 3 = indoor with clutter
    wall_loss_db: float = 6.0         # extra loss per wall crossed [dB]
    sensitivity_dbm: float = -70.0    # received power with 50 % HELLO delivery [dBm]
    transition_db: float = 2.0        # width of the delivery-ratio transition [dB]
    max_range: float = 40.0           # beyond this distance there is no link at all [m]
    min_pdr: float = 0.01             # ratios below this count as 0, above 1 - min_pdr as 1
    occupied_threshold: int = 50      # grid values >= this are walls (-1 unknown = free)
    sample_step: float = 0.0          # line sampling step [m]; 0 = half the grid resolution
    hello_interval: float = 2.0       # olsrd HelloInterval [s]
    lq_window: int = 32               # etx_ff window, 1-s slots
    quickstart_window: int = 4        # etx_ff initial window size
    neighbor_hold_time: float = 20.0  # HelloValidityTime: SYM lost after this without a HELLO [s]
    link_hold_time: float = 40.0      # link/neighbour rows removed after this without a HELLO [s]
    interface: str = "wlan0"          # interface name printed in the tables


def link_probability(distance, walls, params=None):
    """HELLO delivery ratio in [0, 1] for a distance [m] and a wall count (numpy-broadcastable)."""
    p = params or RadioParams()
    d = np.asarray(distance, dtype=float)
    w = np.asarray(walls, dtype=float)
    dd = np.maximum(d, p.ref_distance) / p.ref_distance
    rx = p.tx_power_dbm - p.ref_loss_db - 10.0 * p.path_loss_exponent * np.log10(dd) - p.wall_loss_db * w
    with np.errstate(over="ignore"):
        pdr = 1.0 / (1.0 + np.exp(-(rx - p.sensitivity_dbm) / p.transition_db))
    pdr = np.where(pdr > 1.0 - p.min_pdr, 1.0, pdr)
    pdr = np.where((d > p.max_range) | ~np.isfinite(d) | (pdr < p.min_pdr), 0.0, pdr)
    return float(pdr) if pdr.ndim == 0 else pdr


def count_walls(grid, p0, p1, step=0.0, occupied_threshold=50):
    """Number of separate occupied runs crossed by the segment p0 -> p1 (map metres)."""
    (x0, y0), (x1, y1) = p0, p1
    dist = math.hypot(x1 - x0, y1 - y0)
    step = step if step > 0 else grid.resolution / 2.0
    n = max(2, int(math.ceil(dist / step)) + 1)
    t = np.linspace(0.0, 1.0, n)
    col, row = grid.world_to_cell(x0 + t * (x1 - x0), y0 + t * (y1 - y0))
    ci, ri = np.floor(col).astype(np.int64), np.floor(row).astype(np.int64)
    inside = (ci >= 0) & (ci < grid.width) & (ri >= 0) & (ri < grid.height)
    occ = np.zeros(n, dtype=bool)
    occ[inside] = grid.data[ri[inside], ci[inside]] >= occupied_threshold
    return int(occ[0]) + int(np.count_nonzero(occ[1:] & ~occ[:-1]))


def pair_quality(grid, p0, p1, params=None):
    """(pdr, distance, walls) between two positions; pdr = 0 beyond max_range."""
    p = params or RadioParams()
    d = math.hypot(p1[0] - p0[0], p1[1] - p0[1])
    if d > p.max_range:
        return 0.0, d, 0
    walls = count_walls(grid, p0, p1, p.sample_step, p.occupied_threshold) if grid is not None else 0
    return link_probability(d, walls, p), d, walls


class _RxLink:
    """olsrd etx_ff state of one directed link (receiver hears sender)."""

    __slots__ = ("received", "total", "ptr", "window", "last_heard", "last_seq", "lq", "nlq",
                 "lists_me", "created")

    def __init__(self, p, t):
        self.received = [0.0] * p.lq_window
        self.total = [3.0] * p.lq_window
        self.ptr = 0
        self.window = p.quickstart_window
        self.last_heard = t
        self.last_seq = None
        self.lq = 0
        self.nlq = 0
        self.lists_me = False
        self.created = t


class RadioModel:
    """Per-robot olsrd-like link state driven by robot positions (see the module docstring).

    Args:
        grid: ``mrslam.mapio.Grid`` of the world (None = no walls).
        params: :class:`RadioParams`.
        rng: ``numpy.random.Generator`` for random HELLO losses and phases, or
            None for the deterministic expectation mode.
        ips: ``{prefix: ip}``; robots not listed get ``127.0.1.<n>`` in order of
            first appearance (n = 1, 2, ...).

    Thread-safe: ``update`` (simulator thread) and ``node_state`` (server threads)
    take an internal lock.
    """

    def __init__(self, grid=None, params=None, rng=None, ips=None):
        self.grid = grid
        self.params = params or RadioParams()
        self.rng = rng
        self.ips = dict(ips or {})
        self.t = None
        self.positions = {}
        self.pdr = {}                 # (a, b) unordered sorted prefixes -> delivery ratio
        self._rx = {}                 # receiver prefix -> {sender prefix: _RxLink}
        self._seq = {}                # sender prefix -> HELLO sequence number
        self._phase = {}              # sender prefix -> HELLO phase [s]
        self._next_hello = {}
        self._next_tick = None
        self._lock = threading.Lock()

    # ------------------------------------------------------------------ helpers
    def ip(self, prefix):
        if prefix not in self.ips:
            used = set(self.ips.values())
            k = 1
            while "127.0.1.%d" % k in used:
                k += 1
            self.ips[prefix] = "127.0.1.%d" % k
        return self.ips[prefix]

    def quality(self, a, b):
        """Current static delivery ratio between two robots (0 if unknown)."""
        return self.pdr.get(tuple(sorted((a, b))), 0.0)

    def _recompute_pdr(self):
        names = sorted(self.positions)
        self.pdr = {}
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                pa, pb = self.positions[a], self.positions[b]
                self.pdr[(a, b)] = pair_quality(self.grid, pa, pb, self.params)[0]

    # ------------------------------------------------------------------ time
    def _reset(self, t):
        self._rx = {name: {} for name in self._rx}
        self._next_hello = {name: t + ph for name, ph in self._phase.items()}
        self.t = t
        self._next_tick = math.floor(t) + 1.0

    def update(self, t, positions):
        """Advance to time ``t`` [s] with ``positions`` = {prefix: (x, y)} (absent = radio off)."""
        with self._lock:
            for name in positions:
                self.ip(name)
                self._rx.setdefault(name, {})
                if name not in self._phase:
                    ph = (float(self.rng.uniform(0.0, self.params.hello_interval)) if self.rng is not None
                          else (len(self._phase) * 0.37) % self.params.hello_interval)
                    self._phase[name] = ph
                    self._seq[name] = 0
                    self._next_hello[name] = (t if self.t is None else self.t) + ph
            self.positions = {k: (float(v[0]), float(v[1])) for k, v in positions.items()}
            self._recompute_pdr()
            if self.t is None:
                self.t = float(t)
                self._next_tick = math.floor(self.t) + 1.0
                return
            if t < self.t - self.params.hello_interval:
                self._reset(float(t))                  # clock jumped back (sim restart): start afresh
                return
            if t <= self.t:
                return
            events = []
            for name in self.positions:
                te = self._next_hello[name]
                while te <= t:
                    events.append((te, 1, name))
                    te += self.params.hello_interval
                self._next_hello[name] = te
            for name in set(self._next_hello) - set(self.positions):     # radio off: skip its HELLOs
                while self._next_hello[name] <= t:
                    self._next_hello[name] += self.params.hello_interval
            tk = self._next_tick
            while tk <= t:
                events.append((tk, 0, None))
                tk += 1.0
            self._next_tick = tk
            events.sort()
            for te, kind, name in events:
                if kind == 0:
                    self._lq_timer(te)
                else:
                    self._hello(te, name)
            self.t = float(t)

    def _hello(self, te, sender):
        p = self.params
        self._seq[sender] += 1
        seq = self._seq[sender]
        for recv in self.positions:
            if recv == sender:
                continue
            q = self.quality(sender, recv)
            if q <= 0.0:
                continue
            if self.rng is not None:
                if self.rng.random() >= q:
                    continue
                weight = 1.0
            else:
                weight = q
            links = self._rx[recv]
            ln = links.get(sender)
            if ln is None:
                ln = links[sender] = _RxLink(p, te)
                gap = 1
            else:
                gap = 1 if ln.last_seq is None else max(1, seq - ln.last_seq)
                if gap > 256:                          # etx_ff: a jump in sequence numbers counts as 1
                    gap = 1
            ln.received[ln.ptr] += weight
            ln.total[ln.ptr] += gap if self.rng is not None else 1.0
            ln.last_seq = seq
            ln.last_heard = te
            back = self._rx[sender].get(recv)          # the sender's view of us, announced in its HELLO
            ln.nlq = back.lq if back is not None else 0
            ln.lists_me = back is not None and (te - back.last_heard) <= p.neighbor_hold_time

    def _lq_timer(self, tk):
        p = self.params
        for recv, links in self._rx.items():
            for sender in list(links):
                ln = links[sender]
                if tk - ln.last_heard > p.link_hold_time:
                    del links[sender]
                    continue
                if ln.window < p.lq_window:
                    ln.window += 1
                received = sum(ln.received[:ln.window])
                total = sum(ln.total[:ln.window])
                if total <= 0:
                    ln.lq = 0
                else:
                    missed = int((tk - ln.last_heard) / p.hello_interval)
                    if missed > 1:
                        interval = missed * p.hello_interval
                        # etx_ff: "don't forget missing hellos" -- linear decay over the window
                        received = (0.0 if interval > p.lq_window
                                    else received * (p.lq_window - interval) / p.lq_window)
                    ln.lq = max(0, min(255, int(255.0 * received / total + 1e-9)))
                ln.ptr = (ln.ptr + 1) % p.lq_window
                ln.received[ln.ptr] = 0.0
                ln.total[ln.ptr] = 0.0

    # ------------------------------------------------------------------ olsrd tables
    def _sym(self, recv, sender, now):
        ln = self._rx.get(recv, {}).get(sender)
        return (ln is not None and ln.lists_me and (now - ln.last_heard) <= self.params.neighbor_hold_time)

    def _sym_neighbors(self, node, now):
        return [s for s in self._rx.get(node, {}) if self._sym(node, s, now)]

    def _mprs(self, node, now, sym_of):
        n1 = set(sym_of[node])
        two = {j: set(sym_of.get(j, ())) - n1 - {node} for j in n1}
        uncovered = set().union(*two.values()) if two else set()
        mpr = set()
        for n2 in list(uncovered):
            via = [j for j in n1 if n2 in two[j]]
            if len(via) == 1:
                mpr.add(via[0])
        for j in mpr:
            uncovered -= two[j]
        while uncovered:
            j = max(sorted(n1 - mpr), key=lambda k: len(two[k] & uncovered))
            if not two[j] & uncovered:
                break
            mpr.add(j)
            uncovered -= two[j]
        return mpr

    def node_state(self, prefix):
        """The olsrd view of robot ``prefix`` as a stand-in NodeState (KeyError if unknown)."""
        with self._lock:
            if prefix not in self.ips:
                raise KeyError("unknown robot %r" % prefix)
            now = self.t if self.t is not None else 0.0
            p = self.params
            me = self.ips[prefix]
            links = self._rx.get(prefix, {})
            sym_of = {n: self._sym_neighbors(n, now) for n in self._rx}
            mpr_of = {n: self._mprs(n, now, sym_of) for n in self._rx}
            st = NodeState(main_ip=me, uptime_ms=int(now * 1000),
                           interfaces=[InterfaceState(p.interface, me, "255.255.255.0",
                                                      ".".join(me.split(".")[:3] + ["255"]))])
            for s in sorted(links, key=lambda k: self.ips[k]):
                ln = links[s]
                st.links.append(LinkState(self.ips[s], ln.lq, ln.nlq, me, p.interface))
                sym = s in sym_of[prefix]
                two = [self.ips[k] for k in sym_of.get(s, ()) if k != prefix] if sym else []
                st.neighbors.append(NeighborState(self.ips[s], sym, s in mpr_of[prefix],
                                                  prefix in mpr_of.get(s, ()), 3, two))
            # routes: Dijkstra over symmetric finite-cost links of all robots
            def cost(u, v):
                ln = self._rx[u][v]
                return link_cost_fpm(ln.lq, ln.nlq)
            dist, first, hops = {prefix: 0}, {}, {prefix: 0}
            heap = [(0, 0, prefix, None)]
            done = set()
            while heap:
                d, h, u, f = heapq.heappop(heap)
                if u in done:
                    continue
                done.add(u)
                if f is not None:
                    first[u] = f
                for v in sym_of.get(u, ()):
                    c = cost(u, v)
                    if c >= LINK_COST_BROKEN or v in done:
                        continue
                    nd = d + c
                    if nd < dist.get(v, math.inf):
                        dist[v], hops[v] = nd, h + 1
                        heapq.heappush(heap, (nd, h + 1, v, v if u == prefix else f))
            for v in sorted(first, key=lambda k: self.ips[k]):
                st.routes.append(RouteState(self.ips[v], self.ips[first[v]], hops[v], dist[v], p.interface))
            for u in sorted(done, key=lambda k: self.ips[k]):
                for v in sym_of.get(u, ()):
                    ln = self._rx[u][v]
                    if link_cost_fpm(ln.lq, ln.nlq) < LINK_COST_BROKEN:
                        st.topology.append(TopologyState(self.ips[v], self.ips[u], ln.lq, ln.nlq))
            return st

    def state_provider(self, prefix):
        """A zero-argument callable for OlsrStandinServer serving robot ``prefix``."""
        return lambda: self.node_state(prefix)
