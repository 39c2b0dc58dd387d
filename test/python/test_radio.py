"""Radio model: path loss monotonic in distance and walls, olsrd-like appearance/decay of links."""

import numpy as np
import pytest

from mrslam.mapio import Grid
from mrslam.olsr import OlsrClient, OlsrStandinServer, link_table, parse_txtinfo
from mrslam.olsr.standin import txtinfo_reply
from mrslam.sim.radio import RadioModel, RadioParams, count_walls, link_probability, pair_quality


def walls_grid(xs=(), res=0.05, size=(40.0, 10.0), thickness=0.2, value=100, origin=(0.0, 0.0, 0.0)):
    """Free grid of size (w, h) metres with vertical walls at the given x positions."""
    w, h = int(size[0] / res), int(size[1] / res)
    data = np.zeros((h, w), dtype=np.int8)
    for x in xs:
        c0 = int((x - origin[0]) / res)
        data[:, c0:c0 + max(1, int(thickness / res))] = value
    return Grid(data, res, origin)


def test_probability_monotonic_in_distance():
    p = RadioParams()
    d = np.linspace(0.0, p.max_range + 10.0, 2001)
    for walls in (0, 1, 3):
        q = link_probability(d, walls, p)
        assert np.all(np.diff(q) <= 1e-15) and np.all((q >= 0) & (q <= 1))
    assert link_probability(0.5, 0) > 0.99
    assert link_probability(p.max_range + 0.01, 0) == 0.0 and link_probability(np.inf, 0) == 0.0


def test_probability_monotonic_in_walls():
    p = RadioParams()
    for d in (1.0, 5.0, 12.0, 25.0):
        q = link_probability(d, np.arange(0, 12), p)
        assert np.all(np.diff(q) <= 0) and q[-1] == 0.0
    assert link_probability(10.0, 1) < link_probability(10.0, 0)


def test_count_walls_runs():
    g = walls_grid(xs=(10.0, 20.0, 20.5), thickness=0.2)
    assert count_walls(g, (5.0, 5.0), (8.0, 5.0)) == 0
    assert count_walls(g, (5.0, 5.0), (15.0, 5.0)) == 1
    assert count_walls(g, (15.0, 5.0), (5.0, 5.0)) == 1                  # symmetric
    assert count_walls(g, (5.0, 5.0), (30.0, 5.0)) == 3
    assert count_walls(g, (5.0, 1.0), (30.0, 9.0)) == 3                  # diagonal
    thick = walls_grid(xs=(10.0,), thickness=2.0)
    assert count_walls(thick, (5.0, 5.0), (15.0, 5.0)) == 1             # one thick wall is one wall
    unknown = walls_grid(xs=(10.0,), value=-1)
    assert count_walls(unknown, (5.0, 5.0), (15.0, 5.0)) == 0           # unknown is free
    assert count_walls(g, (-50.0, 5.0), (-40.0, 5.0)) == 0              # outside the grid
    shifted = walls_grid(xs=(10.0,), origin=(-3.0, 2.0, 0.0))
    assert count_walls(shifted, (0.0, 5.0), (12.0, 5.0)) == 1


def test_pair_quality_through_walls_and_range():
    g = walls_grid(xs=(10.0, 14.0, 18.0, 22.0))
    qs = [pair_quality(g, (8.0, 5.0), (x, 5.0))[0] for x in (9.0, 12.0, 16.0, 20.0, 24.0)]
    assert qs == sorted(qs, reverse=True) and qs[0] > qs[-1]
    # same distance, more walls -> not better
    free = walls_grid()
    assert pair_quality(free, (2.0, 5.0), (14.0, 5.0))[0] >= pair_quality(g, (8.0, 5.0), (20.0, 5.0))[0]
    assert pair_quality(free, (0.0, 0.0), (41.0, 0.0)) == (0.0, 41.0, 0)


def run(model, positions, t0, t1, dt=1.0):
    t = t0
    while t <= t1 + 1e-9:
        model.update(t, positions(t) if callable(positions) else positions)
        t += dt
    return t1


def lt(model, prefix):
    return link_table(parse_txtinfo(txtinfo_reply(b"/lin/nei\n", model.node_state(prefix))))


def test_steady_state_lq_monotonic_in_distance():
    ips = {"hub": "10.234.100.1"}
    pos = {"hub": (0.0, 0.0)}
    for k, d in enumerate((2.0, 15.0, 22.0, 27.0, 31.0, 45.0)):
        name = "r%d" % k
        ips[name] = "10.234.100.%d" % (k + 2)
        pos[name] = (d * np.cos(k), d * np.sin(k))           # spread so they are far from each other too
    m = RadioModel(None, RadioParams(), rng=None, ips=ips)
    run(m, pos, 0.0, 80.0)
    tab = lt(m, "hub")
    q = [tab["10.234.100.%d" % (k + 2)].quality_pct if "10.234.100.%d" % (k + 2) in tab else 0.0 for k in range(6)]
    assert q == sorted(q, reverse=True) and q[0] == 100.0 and q[-1] == 0.0
    assert "10.234.100.7" not in tab                         # 45 m > max_range: never a link
    assert 0 < q[3] < q[1]


def test_link_appears_then_decays_and_vanishes_out_of_range():
    m = RadioModel(None, rng=None, ips={"a": "127.0.1.1", "b": "127.0.1.2"})
    near = {"a": (0.0, 0.0), "b": (3.0, 0.0)}
    m.update(0.0, near)
    m.update(3.0, near)
    first = lt(m, "b")
    assert "127.0.1.1" in first and first["127.0.1.1"].lq < 0.5         # etx_ff quick start: low at first
    run(m, near, 4.0, 60.0)
    good = lt(m, "b")["127.0.1.1"]
    assert (good.lq, good.nlq, good.etx, good.sym) == (1.0, 1.0, 1.0, True)
    far = {"a": (0.0, 0.0), "b": (100.0, 0.0)}
    seen = []
    for t in range(61, 121):
        m.update(float(t), far)
        tab = lt(m, "b")
        seen.append((t, tab.get("127.0.1.1")))
    present = [(t, x) for t, x in seen if x is not None]
    lqs = [x.lq for _, x in present]
    assert lqs == sorted(lqs, reverse=True) and lqs[-1] == 0.0        # LQ decays to 0 ...
    assert all(x.nlq == 1.0 for _, x in present)                      # ... NLQ frozen (nothing new heard)
    t_sym_off = min(t for t, x in present if not x.sym)
    t_gone = min(t for t, x in seen if x is None)
    assert 15 <= t_sym_off - 60 <= 25 and 35 <= t_gone - 60 <= 45    # like the 0.9.8 captures
    assert m.node_state("b").routes == []


def test_hidden_node_relay_routes_and_mpr():
    # a and c 30 m apart behind three walls (no direct link), b in the middle sees both
    g = walls_grid(xs=(12.0, 14.0, 16.0), size=(40.0, 10.0))
    ips = {"a": "127.0.1.1", "b": "127.0.1.2", "c": "127.0.1.3"}
    m = RadioModel(g, rng=None, ips=ips)
    pos = {"a": (0.0, 5.0), "b": (15.0, 9.9), "c": (30.0, 5.0)}
    assert m.quality("a", "c") == 0.0 or pair_quality(g, pos["a"], pos["c"])[0] == 0.0
    run(m, pos, 0.0, 60.0)
    a = parse_txtinfo(txtinfo_reply(b"/all\n", m.node_state("a")))
    assert [n.ip for n in a.neighbors] == ["127.0.1.2"] and a.neighbors[0].mpr
    assert a.two_hop == {"127.0.1.2": ["127.0.1.3"]}
    r = {x.destination: x for x in a.routes}
    assert r["127.0.1.3"].gateway == "127.0.1.2" and r["127.0.1.3"].metric == 2
    b = parse_txtinfo(txtinfo_reply(b"/nei\n", m.node_state("b")))
    assert all(n.mprs and not n.mpr for n in b.neighbors)


def test_random_mode_fluctuates_in_steps_but_stays_ordered():
    p = RadioParams()
    m = RadioModel(None, p, rng=np.random.default_rng(7))
    pos = {"a": (0.0, 0.0), "b": (2.0, 0.0), "c": (29.0, 0.0)}
    run(m, pos, 0.0, 90.0)
    st = m.node_state("a")
    lq = {ln.remote_ip: ln.lq for ln in st.links}
    ip_b, ip_c = m.ip("b"), m.ip("c")
    assert lq[ip_b] == 255 and 0 < lq[ip_c] < 255                 # 8-bit values


def test_standin_server_serves_radio_state_to_the_poller():
    m = RadioModel(None, rng=None, ips={"robot_0": "127.0.1.7", "robot_1": "127.0.1.8"})
    run(m, {"robot_0": (0.0, 0.0), "robot_1": (24.0, 0.0)}, 0.0, 50.0)
    with OlsrStandinServer("127.0.1.7", 0, m.state_provider("robot_0")) as srv:
        c = OlsrClient("127.0.1.7", srv.address[1], timeout=1.0)
        c.poll()
        info = c.link_table()["127.0.1.8"]
    want = link_probability(24.0, 0) ** 2 * 100
    assert info.sym and info.quality_pct == pytest.approx(want, abs=2.0)
    with pytest.raises(KeyError):
        m.node_state("robot_9")


def test_clock_jump_back_resets_and_absent_robot_is_radio_off():
    m = RadioModel(None, rng=None)
    pos = {"a": (0.0, 0.0), "b": (1.0, 0.0)}
    run(m, pos, 0.0, 40.0)
    assert m.ip("a") == "127.0.1.1" and m.ip("b") == "127.0.1.2"
    assert lt(m, "a")["127.0.1.2"].quality_pct == 100.0
    run(m, {"a": (0.0, 0.0)}, 41.0, 90.0)                            # b switched off: no goodbye
    assert lt(m, "a") == {}
    run(m, pos, 0.0, 5.0)                                            # sim restarted at t = 0
    assert m.t == 5.0 and "127.0.1.2" in lt(m, "a")


def test_random_loss_30_percent_gives_about_49_percent_quality():
    p = RadioParams()
    lo, hi = 1.0, p.max_range                     # distance with a 70 % delivery ratio
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if link_probability(mid, 0, p) > 0.7 else (lo, mid)
    m = RadioModel(None, p, rng=np.random.default_rng(3), ips={"a": "127.0.1.1", "b": "127.0.1.2"})
    pos = {"a": (0.0, 0.0), "b": (lo, 0.0)}
    lqs, qs = [], []
    for t in range(0, 400):
        m.update(float(t), pos)
        if t >= 40:
            info = lt(m, "a").get("127.0.1.2")
            if info is not None:
                lqs.append(info.lq)
                qs.append(info.quality_pct)
    assert len(lqs) > 300 and 0.62 < np.mean(lqs) < 0.78 and 40 < np.mean(qs) < 58
    assert len(set(lqs)) > 5                      # etx_ff values move in steps
