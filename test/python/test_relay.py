"""Relaying partial maps with their placements (mrslam.relay): every robot merged once."""

import math

import numpy as np
import pytest

from mrslam import merge
from mrslam.geometry import between, compose
from mrslam.mapio import Grid
from mrslam.relay import Contribution, MapStart, TeamMaps
from devel_space import run_with_devel  # noqa: E402 (this folder is on sys.path)

RES = 0.05


def _world():
    """A 12 m x 8 m building: outer walls, two inner walls with doors, a pillar."""
    w = np.zeros((160, 240), np.int8)
    w[[0, -1], :] = 100
    w[:, [0, -1]] = 100
    w[:, 80] = 100
    w[60:75, 80] = 0
    w[90, 80:] = 100
    w[90, 150:170] = 0
    w[30:36, 40:46] = 100
    return w


def _partial(world, start, cols):
    """The part of the world a robot starting at `start` (x, y, theta in the world) has seen,
    in its own map frame: the world's columns `cols` known, the rest unknown."""
    known = np.full(world.shape, -1, np.int8)
    known[:, cols[0]:cols[1]] = world[:, cols[0]:cols[1]]
    # the world grid's origin is the world frame's (0, 0); in the robot's map frame the grid
    # sits at the inverse of its start pose
    return Grid(known, RES, between(start, (0.0, 0.0, 0.0)))


STARTS = {"robot_0": (1.0, 1.0, 0.0), "robot_1": (6.0, 2.0, math.radians(30)),
          "robot_2": (10.0, 6.0, math.radians(-100))}
COLS = {"robot_0": (0, 100), "robot_1": (60, 180), "robot_2": (150, 240)}


def _truth(a, b):
    """Pose of b's map frame in a's map frame."""
    return between(STARTS[a], STARTS[b])


@pytest.fixture(scope="module")
def maps():
    world = _world()
    return world, {r: _partial(world, STARTS[r], COLS[r]) for r in STARTS}


def _render(me, team, maps):
    gm = merge.GlobalMap(RES)
    gm.set(me, maps[me])
    for c in team.contributions():
        gm.set(c.robot, c.grid, c.pose)
    return gm


def _occupied_world_cells(grid, me):
    """Occupied cells of a global grid in `me`'s map frame, as world cell indices."""
    rows, cols = np.nonzero(grid.data >= 65)
    x = grid.origin[0] + (cols + 0.5) * grid.resolution
    y = grid.origin[1] + (rows + 0.5) * grid.resolution
    s = STARTS[me]
    c, sn = math.cos(s[2]), math.sin(s[2])
    wx, wy = s[0] + c * x - sn * y, s[1] + sn * x + c * y
    return np.floor(wx / RES).astype(int), np.floor(wy / RES).astype(int)


def test_robot_never_met_is_placed_through_the_teammate_that_met_both(maps):
    """robot_0 never meets robot_2: robot_1 relays robot_2's partial map with its placement."""
    _, m = maps
    r1 = TeamMaps("robot_1")
    for k in ("robot_0", "robot_2"):
        r1.set_direct(k, m[k], 10.0)
        r1.set_aligned(k, _truth("robot_1", k))
    r0 = TeamMaps("robot_0")
    r0.set_direct("robot_1", m["robot_1"], 11.0)
    assert r0.placement("robot_2") is None
    r0.set_relays("robot_1", [c for c in r1.contributions() if c.robot != "robot_0"])
    assert r0.placement("robot_2") is None          # robot_1 not placed by robot_0 yet
    r0.set_aligned("robot_1", _truth("robot_0", "robot_1"))
    pose, via = r0.placement("robot_2")
    assert via == "robot_1"
    np.testing.assert_allclose(pose, _truth("robot_0", "robot_2"), atol=1e-9)
    assert {c.robot: c.via for c in r0.contributions()} == {"robot_1": "", "robot_2": "robot_1"}


def test_no_doubled_walls_when_a_teammate_echoes_ones_own_map(maps):
    """The seed exchanged global maps: robot_1's held robot_0's walls placed by robot_1's estimate,
    and merging it brought a second copy of them back to robot_0, a cell off. Relayed
    contributions never carry the receiver's own map, and each robot's map is merged once."""
    world, m = maps
    off = (0.05, 0.0, 0.0)                           # robot_1's estimate of robot_0: a cell off
    r1 = TeamMaps("robot_1")
    r1.set_direct("robot_0", m["robot_0"])
    r1.set_aligned("robot_0", compose(_truth("robot_1", "robot_0"), off))
    r1.set_direct("robot_2", m["robot_2"])
    r1.set_aligned("robot_2", _truth("robot_1", "robot_2"))
    relayed = r1.contributions()                     # everything robot_1 holds, robot_0 included
    assert "robot_0" in {c.robot for c in relayed}

    r0 = TeamMaps("robot_0")
    r0.set_direct("robot_1", m["robot_1"])
    r0.set_aligned("robot_1", _truth("robot_0", "robot_1"))
    r0.set_relays("robot_1", relayed)                # even if a sender relays one's own map back
    assert "robot_0" not in r0.robots()
    got = _render("robot_0", r0, m).render()

    # every occupied cell of robot_0's global map is on a wall of the world (within a cell of
    # sub-cell rendering), and a wall seen by robot_0 only is one cell thick
    wx, wy = _occupied_world_cells(got, "robot_0")
    ok = (wx >= 0) & (wx < world.shape[1]) & (wy >= 0) & (wy < world.shape[0])
    near = np.zeros(world.shape, bool)
    occ = world == 100
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            near |= np.roll(np.roll(occ, dr, 0), dc, 1)
    assert ok.all() and near[wy, wx].all()
    # the pillar, seen by robot_0 alone, is exactly as robot_0 mapped it: nobody else's evidence
    pillar = _pillar_cells(got, "robot_0")
    own = merge.GlobalMap(RES)
    own.set("robot_0", m["robot_0"])
    assert pillar == _pillar_cells(own.render(), "robot_0") and len(pillar) == 36

    # the seed's way, robot_1's global map merged whole, brings robot_0's walls back a cell off
    seed = merge.GlobalMap(RES)
    seed.set("robot_0", m["robot_0"])
    seed.set("robot_1_global", _render("robot_1", r1, m).render(), _truth("robot_0", "robot_1"))
    assert _pillar_cells(seed.render(), "robot_0") != pillar


def _pillar_cells(grid, me):
    """Occupied world cells (col, row) around the pillar (world rows 30-35, cols 40-45)."""
    wx, wy = _occupied_world_cells(grid, me)
    sel = (wy >= 25) & (wy < 41) & (wx >= 35) & (wx < 51)
    return set(zip(wx[sel].tolist(), wy[sel].tolist()))


def test_own_alignment_beats_a_relay_and_the_relay_used_stays(maps):
    _, m = maps
    r2 = TeamMaps("robot_2")
    for v in ("robot_1", "robot_3"):
        r2.set_direct(v, m["robot_1"])
        r2.set_aligned(v, (1.0, 0.0, 0.0))
    far = Contribution("robot_0", "", (5.0, 0.0, 0.0), 1.0, m["robot_0"])
    near = Contribution("robot_0", "", (4.0, 0.0, 0.0), 1.0, m["robot_0"])
    r2.set_relays("robot_3", [far])
    assert r2.placement("robot_0") == ((6.0, 0.0, 0.0), "robot_3")
    r2.set_relays("robot_1", [near])                 # a second relay: the first one is kept
    assert r2.placement("robot_0") == ((6.0, 0.0, 0.0), "robot_3")
    r2.set_relays("robot_3", [])                     # robot_3 no longer relays it
    assert r2.placement("robot_0") == ((5.0, 0.0, 0.0), "robot_1")
    r2.set_aligned("robot_0", (4.9, 0.1, 0.0))
    assert r2.placement("robot_0") == ((4.9, 0.1, 0.0), "")
    known = TeamMaps("robot_2", known={"robot_0": (7.0, 0.0, 0.0)})
    known.set_aligned("robot_0", (4.9, 0.1, 0.0))
    assert known.placement("robot_0") == ((7.0, 0.0, 0.0), "")


def test_newest_copy_of_a_map_is_merged_wherever_it_came_from(maps):
    _, m = maps
    old, new = m["robot_0"], m["robot_0"].copy()
    r2 = TeamMaps("robot_2")
    r2.set_direct("robot_1", m["robot_1"])
    r2.set_aligned("robot_1", (0.0, 0.0, 0.0))
    r2.set_direct("robot_0", old, 50.0)              # met robot_0 at t = 50 s, not aligned
    r2.set_relays("robot_1", [Contribution("robot_0", "", (1.0, 2.0, 0.0), 80.0, new)])
    assert r2.newest_map("robot_0") == (new, 80.0)
    [c0] = [c for c in r2.contributions() if c.robot == "robot_0"]
    assert c0.grid is new and c0.pose == (1.0, 2.0, 0.0) and c0.via == "robot_1"
    r2.set_direct("robot_0", old, 90.0)
    assert r2.newest_map("robot_0") == (old, 90.0)


def test_a_placement_resting_on_ones_own_alignment_is_not_taken_back(maps):
    """Relays name their origin: after robot_1 restarts (its alignment of robot_0 gone), robot_2's
    relay of robot_0, which rests on robot_1's old alignment, must not place robot_0 on robot_1,
    or the three would place robot_0 round a loop that nothing anchors."""
    _, m = maps
    r1 = TeamMaps("robot_1")
    r1.set_direct("robot_0", m["robot_0"])
    r1.set_aligned("robot_0", (2.0, 0.0, 0.0))
    [c] = r1.contributions()
    assert (c.robot, c.via, c.origin) == ("robot_0", "", "robot_1")
    r2 = TeamMaps("robot_2")
    r2.set_direct("robot_1", m["robot_1"])
    r2.set_aligned("robot_1", (1.0, 0.0, 0.0))
    r2.set_relays("robot_1", [c._replace(via="robot_1")])
    [c2] = [x for x in r2.contributions() if x.robot == "robot_0"]
    assert (c2.via, c2.origin, c2.pose) == ("robot_1", "robot_1", (3.0, 0.0, 0.0))
    # robot_1 restarts: it knows robot_2 (aligned), not robot_0; robot_2 relays robot_0 back
    r1 = TeamMaps("robot_1")
    r1.set_direct("robot_2", m["robot_2"])
    r1.set_aligned("robot_2", (-1.0, 0.0, 0.0))
    r1.set_relays("robot_2", [c2._replace(via="robot_2")])
    assert r1.placement("robot_0") is None and "robot_0" not in r1.robots()
    # a relay resting on someone else's alignment is taken, and names that origin on
    r3 = TeamMaps("robot_3")
    r3.set_direct("robot_2", m["robot_2"])
    r3.set_aligned("robot_2", (0.0, 1.0, 0.0))
    r3.set_relays("robot_2", [c2._replace(via="robot_2")])
    [c3] = [x for x in r3.contributions() if x.robot == "robot_0"]
    assert (c3.via, c3.origin) == ("robot_2", "robot_1")


def test_a_line_of_four_robots_places_the_far_end_through_two_relays(maps):
    """0 - 1 - 2 - 3: robot_3 only meets robot_2, which placed robot_0 through robot_1."""
    _, m = maps
    poses = {"robot_0": (0.0, 0.0, 0.0), "robot_1": (3.0, 1.0, 0.4), "robot_2": (6.0, -2.0, -1.0),
             "robot_3": (9.0, 4.0, 2.5)}
    rel = {(a, b): between(poses[a], poses[b]) for a in poses for b in poses}
    t1 = TeamMaps("robot_1")
    t1.set_direct("robot_0", m["robot_0"])
    t1.set_aligned("robot_0", rel["robot_1", "robot_0"])
    t2 = TeamMaps("robot_2")
    t2.set_direct("robot_1", m["robot_1"])
    t2.set_aligned("robot_1", rel["robot_2", "robot_1"])
    t2.set_relays("robot_1", t1.contributions())
    t3 = TeamMaps("robot_3")
    t3.set_direct("robot_2", m["robot_2"])
    t3.set_aligned("robot_2", rel["robot_3", "robot_2"])
    t3.set_relays("robot_2", [c for c in t2.contributions() if c.robot != "robot_3"])
    got = {c.robot: c for c in t3.contributions()}
    assert sorted(got) == ["robot_0", "robot_1", "robot_2"]
    for k in ("robot_0", "robot_1"):
        assert got[k].via == "robot_2"
        np.testing.assert_allclose(got[k].pose, rel["robot_3", k], atol=1e-9)


def test_a_teammate_that_restarts_is_placed_again_only_from_its_new_map_frame(maps):
    """robot_1 restarts (new epoch): its old alignment, its old-frame copies relayed by others
    and the placements relayed *through* it in its old frame are no longer used."""
    _, m = maps
    r0 = TeamMaps("robot_0")
    old, new = m["robot_1"], m["robot_1"].copy()
    assert r0.set_direct("robot_1", old, 10.0, epoch=100.0) == set()
    r0.set_aligned("robot_1", (1.0, 0.0, 0.0), epoch=100.0)
    r0.set_relays("robot_1", [Contribution("robot_2", "", (2.0, 0.0, 0.0), 9.0, m["robot_2"],
                                           "robot_1", 50.0)])
    r0.set_direct("robot_3", m["robot_0"], 5.0, epoch=70.0)
    r0.set_aligned("robot_3", (0.0, 3.0, 0.0))
    r0.set_relays("robot_3", [Contribution("robot_1", "", (4.0, 0.0, 0.0), 20.0, old, "robot_3", 100.0)])
    assert r0.placement("robot_1") == ((1.0, 0.0, 0.0), "")
    assert r0.placement("robot_2") == ((3.0, 0.0, 0.0), "robot_1")
    # robot_1's new run: a map of epoch 200 arrives
    assert r0.set_direct("robot_1", new, 30.0, epoch=200.0) == {"robot_1"}
    assert r0.placement("robot_1") is None          # not aligned in its new frame yet
    assert r0.newest_map("robot_1") == (new, 30.0)  # robot_3's relayed copy is of epoch 100
    assert r0.placement("robot_2") is None          # placed through robot_1's old frame
    # a late packet of the old run changes nothing
    assert r0.set_direct("robot_1", old, 40.0, epoch=100.0) == set()
    assert r0.newest_map("robot_1") == (new, 30.0)
    r0.set_aligned("robot_1", (-1.0, 2.0, 0.5), epoch=200.0)
    assert r0.placement("robot_1") == ((-1.0, 2.0, 0.5), "")
    # robot_1's relays from before its restart are gone at map_exchange; new ones are in its new frame
    r0.set_relays("robot_1", [Contribution("robot_2", "", (0.5, 0.0, 0.0), 35.0, m["robot_2"],
                                           "robot_1", 50.0)])
    np.testing.assert_allclose(r0.placement("robot_2")[0], compose((-1.0, 2.0, 0.5), (0.5, 0.0, 0.0)))
    # a relay can also be the first to show a robot's new epoch
    r2 = TeamMaps("robot_2")
    r2.set_direct("robot_1", old, 10.0, epoch=100.0)
    r2.set_aligned("robot_1", (1.0, 0.0, 0.0))
    r2.set_direct("robot_0", m["robot_0"], 10.0, epoch=1.0)
    r2.set_aligned("robot_0", (0.0, 1.0, 0.0))
    assert r2.set_relays("robot_0", [Contribution("robot_1", "", (2.0, 0.0, 0.0), 31.0, new,
                                                  "robot_0", 200.0)]) == {"robot_1"}
    assert r2.placement("robot_1") == ((2.0, 1.0, 0.0), "robot_0")
    assert r2.newest_map("robot_1") == (new, 31.0)


def test_known_start_poses_hold_for_the_first_run_only(maps):
    _, m = maps
    t = TeamMaps("robot_0", known={"robot_1": (2.0, 0.0, 0.0)})
    assert t.placement("robot_1") == ((2.0, 0.0, 0.0), "")     # before any map
    t.set_direct("robot_1", m["robot_1"], 1.0, epoch=100.0)
    assert t.placement("robot_1") == ((2.0, 0.0, 0.0), "")
    assert t.set_direct("robot_1", m["robot_1"], 2.0, epoch=200.0) == {"robot_1"}
    assert t.placement("robot_1") is None                       # restarted elsewhere: unplaced


def _ns(t):
    return int(round(t * 1e9))


def test_a_new_map_is_told_from_an_update_only_once_the_slam_node_keeps_its_start_time():
    # mrslam's SLAM node: map_load_time is when the map began, for every update (times in ns)
    s = MapStart()
    assert not s.update(_ns(100), _ns(100))
    assert not s.update(_ns(100), _ns(100))     # a latched map delivered twice proves nothing
    assert not s.keeps and s.same_frame(_ns(55))
    assert not s.update(_ns(100), _ns(105))     # an update: same start time, newer stamp
    assert s.keeps
    assert not s.update(_ns(100), _ns(110))
    assert not s.update(_ns(100), _ns(110))     # delivered again
    assert s.same_frame(_ns(100)) and s.same_frame(0) and not s.same_frame(_ns(99))
    assert not s.same_frame(_ns(100) - 1)       # exact: a nanosecond is another map
    assert s.update(_ns(230), _ns(231))         # restarted: a new map, a new start time
    assert s.began == _ns(230) and s.same_frame(_ns(230)) and not s.same_frame(_ns(100))
    assert not s.update(_ns(230), _ns(236))
    # restarted on a bag played again from its start: the same first scan, stamps go back
    assert s.update(_ns(230), _ns(230))
    assert not s.update(_ns(230), _ns(240))
    # slam_karto-like nodes set it to each update's time; gmapping-like ones leave it 0
    for began in ((10, 20, 30, 40), (0, 0, 0, 0)):
        s = MapStart()
        assert not any(s.update(_ns(b), _ns(10 * k)) for k, b in enumerate(began))
        assert s.same_frame(_ns(1234))
    s = MapStart()                        # a map without map_load_time says nothing either
    assert not s.update(_ns(100), _ns(100)) and not s.update(_ns(100), _ns(101))
    assert not s.update(0, _ns(102)) and s.began == _ns(100)


ROUND_TRIP = r"""
import numpy as np, rospy
from mrslam.mapio import Grid
from mrslam.nodes.rosconv import contributions_to_msg, MapContributionsNp
from mrslam.relay import Contribution, MapStart
from io import BytesIO
g = Grid(np.zeros((4, 4), np.int8), 0.05)
bad = 0
for k in range(2000):       # sim stamps on a 0.1 s grid and odd ones (floats lose the last ns)
    t = rospy.Time(54 + k // 10, (k % 10) * 100000000 + (0 if k % 2 else 559698807 % 100000000))
    s = MapStart()
    s.update(t.to_nsec(), t.to_nsec()); s.update(t.to_nsec(), t.to_nsec() + 1)
    msg = contributions_to_msg([Contribution("robot_1", "", (0.0, 0.0, 0.0), 1.0, g)], "robot_0/map",
                               rospy.Time(1), s.began)
    buf = BytesIO(); msg.serialize_numpy(buf, np)
    back = MapContributionsNp(); back.deserialize_numpy(buf.getvalue(), np)
    bad += not s.same_frame(back.map_began.to_nsec())
print("bad", bad)
"""


def test_the_map_start_survives_the_trip_through_a_contributions_message():
    p = run_with_devel(ROUND_TRIP)
    assert p.returncode == 0 and p.stdout.split() == ["bad", "0"], p.stdout + p.stderr


def test_when_the_own_slam_map_begins_anew_every_placement_in_the_old_frame_goes(maps):
    """robot_0's SLAM node restarts: its alignments, given start poses and what was placed
    through them go; the teammates' maps and relays stay, and a new alignment places again."""
    _, m = maps
    r0 = TeamMaps("robot_0", known={"robot_3": (0.0, 5.0, 0.0)})
    r0.set_direct("robot_1", m["robot_1"], 10.0, epoch=100.0)
    r0.set_aligned("robot_1", _truth("robot_0", "robot_1"))
    r0.set_relays("robot_1", [Contribution("robot_2", "", _truth("robot_1", "robot_2"), 9.0,
                                           m["robot_2"], "robot_1", 50.0)])
    r0.set_direct("robot_3", m["robot_0"], 5.0, epoch=70.0)
    assert {c.robot for c in r0.contributions()} == {"robot_1", "robot_2", "robot_3"}
    r0.restart_own()
    assert r0.contributions() == []
    assert all(r0.placement(r) is None for r in ("robot_1", "robot_2", "robot_3"))
    assert r0.newest_map("robot_1") == (m["robot_1"], 10.0)     # maps kept, to align again
    assert r0.newest_map("robot_2") == (m["robot_2"], 9.0)
    moved = (0.5, -1.0, 0.2)              # the new map frame is elsewhere
    r0.set_aligned("robot_1", compose(moved, _truth("robot_0", "robot_1")))
    pose, via = r0.placement("robot_2")
    assert via == "robot_1"
    np.testing.assert_allclose(pose, compose(moved, _truth("robot_0", "robot_2")), atol=1e-9)
    assert r0.placement("robot_3") is None    # a given start pose is of the first map only


def test_a_restarted_holder_knows_its_map_again_from_the_state_it_left():
    slam = "http://127.0.1.3:41231/"
    s = MapStart()
    fresh = s.state(17.5)                         # nothing known yet: only the epoch floor
    m, epoch, floor = MapStart.from_state(fresh)
    assert (m.began, m.keeps, epoch, floor) == (None, False, 17.5, 17.5)
    assert not m.carried_on_by(_ns(1.7e9), _ns(1.7e9), slam)
    s.update(_ns(1.7e9), _ns(1.7e9), slam)
    assert not MapStart.from_state(s.state(17.5))[0].carried_on_by(_ns(1.7e9), _ns(1.7e9), slam)
    s.update(_ns(1.7e9), _ns(1.7e9) + 5, slam)   # now known to keep map_load_time
    state = s.state(17.5, floor=20.0)
    # strings for the nanoseconds: XML-RPC integers are 32 bits, floats lose the last ns
    assert state == {"began": str(_ns(1.7e9)), "stamp": str(_ns(1.7e9) + 5), "keeps": True,
                     "publisher": slam, "epoch": 17.5, "floor": 20.0}
    saved, epoch, floor = MapStart.from_state(state)
    assert (epoch, floor) == (17.5, 20.0)
    # the same map from the same process (latched again, or updated since): carried on
    assert saved.carried_on_by(_ns(1.7e9), _ns(1.7e9) + 5, slam)
    assert saved.carried_on_by(_ns(1.7e9), _ns(1.7e9) + 9, slam)
    # another map: the SLAM node restarted (a new start, or a new process: a simulator restarted
    # from the same time gives the same first stamp), a bag played again (the stamp went back),
    # or a publisher that could not be looked up
    assert not saved.carried_on_by(_ns(1.7e9) + 1, _ns(1.7e9) + 9, slam)
    assert not saved.carried_on_by(_ns(1.7e9), _ns(1.7e9) + 9, "http://127.0.1.3:50000/")
    assert not saved.carried_on_by(_ns(1.7e9), _ns(1.7e9) + 4, slam)
    assert not saved.carried_on_by(_ns(1.7e9), _ns(1.7e9) + 9, "")
    # carried on, it still tells a later restart of the SLAM node
    assert not saved.update(_ns(1.7e9), _ns(1.7e9) + 10, slam)
    assert saved.update(_ns(1.8e9), _ns(1.8e9), slam)


GOOD = {"began": "1", "stamp": "2", "keeps": True, "publisher": "http://h:1/", "epoch": 1.0}


@pytest.mark.parametrize("change", [
    None, {"began": "abc"}, {"began": "-1"}, {"began": float("inf")}, {"stamp": "-2"},
    {"epoch": float("nan")}, {"epoch": "later"}, {"epoch": -3.0}, {"epoch": 0.0}, {"epoch": 1e300},
    {"floor": 0.5}, {"keeps": "yes"}, {"publisher": 3}, {"began": None}])
def test_a_malformed_saved_map_state_is_refused(change):
    state = None if change is None else dict(GOOD, **change)
    with pytest.raises(ValueError):
        MapStart.from_state(state)
    for missing in GOOD:
        with pytest.raises(ValueError):
            MapStart.from_state({k: v for k, v in GOOD.items() if k != missing})
    assert MapStart.from_state(GOOD)[1:] == (1.0, 1.0)      # floor defaults to the epoch


def test_valid_epoch_is_wall_clock_seconds_below_the_limit():
    assert MapStart.valid_epoch(1.8e9) and MapStart.valid_epoch(1.8e9, zero_ok=True)
    assert not MapStart.valid_epoch(0.0) and MapStart.valid_epoch(0.0, zero_ok=True)
    for bad in (-1.0, MapStart.EPOCH_MAX, 1e15, float("nan"), float("inf")):
        assert not MapStart.valid_epoch(bad) and not MapStart.valid_epoch(bad, zero_ok=True), bad


def test_a_teammates_placement_of_me_places_it_below_my_own_alignment(maps):
    """robot_1 aligned robot_2's map, robot_2 found nothing: robot_2 places robot_1 by the inverse
    of robot_1's placement (checked by the merger), its own alignment wins once there is one, and
    what robot_2 relays rests on robot_1 (origin robot_1), so it never goes back to robot_1."""
    _, m = maps
    r2 = TeamMaps("robot_2")
    r2.set_direct("robot_1", m["robot_1"], 10.0, epoch=5.0)
    assert r2.placement("robot_1") is None and r2.how_placed("robot_1") is None
    recip = between(_truth("robot_1", "robot_2"), (0.0, 0.0, 0.0))       # inverted
    r2.set_reciprocal("robot_1", recip)
    assert r2.placement("robot_1") == (recip, "") and r2.how_placed("robot_1") == "reciprocal"
    np.testing.assert_allclose(recip, _truth("robot_2", "robot_1"), atol=1e-9)
    (c,) = r2.contributions()
    assert (c.robot, c.via, c.origin) == ("robot_1", "", "robot_1")
    # robot_1 relays robot_0: robot_2 places robot_0 through the reciprocally placed robot_1
    r1 = TeamMaps("robot_1")
    r1.set_direct("robot_0", m["robot_0"], 9.0)
    r1.set_aligned("robot_0", _truth("robot_1", "robot_0"))
    r2.set_relays("robot_1", r1.contributions())
    pose, via = r2.placement("robot_0")
    assert via == "robot_1" and r2.how_placed("robot_0") == "relay"
    np.testing.assert_allclose(pose, _truth("robot_2", "robot_0"), atol=1e-9)
    # its own alignment takes precedence; forgetting the reciprocal one changes nothing then
    mine = compose(_truth("robot_2", "robot_1"), (0.02, 0.0, 0.0))
    r2.set_aligned("robot_1", mine)
    assert r2.placement("robot_1") == (mine, "") and r2.how_placed("robot_1") == "aligned"
    assert {c.robot: c.origin for c in r2.contributions()}["robot_1"] == "robot_2"
    r2.aligned.clear()
    r2.set_reciprocal("robot_1", None)
    assert r2.placement("robot_1") is None and r2.placement("robot_0") is None


def test_a_teammates_placement_of_me_holds_for_its_epoch_and_my_map_frame_only(maps):
    _, m = maps
    r2 = TeamMaps("robot_2")
    r2.set_direct("robot_1", m["robot_1"], 10.0, epoch=5.0)
    r2.set_reciprocal("robot_1", (1.0, 2.0, 0.3))
    assert r2.how_placed("robot_1") == "reciprocal"
    r2.set_direct("robot_1", m["robot_1"], 11.0, epoch=6.0)    # robot_1 restarted: a new frame
    assert r2.placement("robot_1") is None
    r2.set_reciprocal("robot_1", (1.0, 2.0, 0.3))              # placed again in its new frame
    assert r2.how_placed("robot_1") == "reciprocal"
    r2.restart_own()                                            # my own map began anew
    assert r2.placement("robot_1") is None and not r2.reciprocal
    r2.set_reciprocal("robot_2", (1.0, 2.0, 0.3))              # never a placement of myself
    assert "robot_2" not in r2.reciprocal
