"""Occupancy grid fusion: semantics, growth, transforms, speed, CLI."""

import math
import os
import subprocess
import sys

import numpy as np
import pytest

from mrslam.mapio import Grid, load_map, save_map
from mrslam.merge import GlobalMap, merge
from devel_space import run_with_devel  # noqa: E402 (this folder is on sys.path)

ROOT = os.path.normpath(os.path.join(os.path.dirname(__file__), "..", ".."))


def grid(rows, res=1.0, origin=(0.0, 0.0, 0.0)):
    return Grid(np.array(rows, np.int8), res, origin)


def test_unknown_never_overwrites_known():
    a = grid([[0, 100], [-1, -1]])
    b = grid([[-1, -1], [100, 0]])
    for order in ([a, b], [b, a]):
        g = merge([(x, (0, 0, 0)) for x in order], 1.0)
        assert g.data.tolist() == [[0, 100], [100, 0]] or g.data[0, 0] <= 10
        assert g.data[0, 0] <= 10 and g.data[0, 1] >= 90 and g.data[1, 0] >= 90 and g.data[1, 1] <= 10


def test_agreeing_evidence_reinforces():
    a = grid([[70, 30]])
    one = merge([(a, (0, 0, 0))], 1.0)
    two = merge([(a, (0, 0, 0)), (a.copy(), (0, 0, 0))], 1.0)
    assert two.data[0, 0] > one.data[0, 0] >= 65
    assert two.data[0, 1] < one.data[0, 1] <= 35


def test_conflict_resolved_by_evidence_not_draw_order():
    occ = grid([[100]])
    free = grid([[0]])
    weak_occ = grid([[70]])
    g1 = merge([(occ, (0, 0, 0)), (free, (0, 0, 0)), (free.copy(), (0, 0, 0))], 1.0)
    g2 = merge([(free, (0, 0, 0)), (free.copy(), (0, 0, 0)), (occ, (0, 0, 0))], 1.0)
    assert g1.data[0, 0] == g2.data[0, 0] < 20  # two free beat one occupied, either order
    g3 = merge([(weak_occ, (0, 0, 0)), (free, (0, 0, 0))], 1.0)
    g4 = merge([(free, (0, 0, 0)), (weak_occ, (0, 0, 0))], 1.0)
    assert g3.data[0, 0] == g4.data[0, 0] < 20   # strong free beats weak occupied
    tie = merge([(occ, (0, 0, 0)), (free, (0, 0, 0))], 1.0)
    assert tie.data[0, 0] == 50                  # equal evidence: undecided, still known


def test_output_grows_to_fit_translated_contribution():
    a = grid(np.zeros((10, 10)), res=0.1)
    b = grid(np.full((10, 10), 100), res=0.1)
    g = merge([(a, (0, 0, 0)), (b, (2.0, 0.5, 0.0))], 0.1)
    assert g.width == 30 and g.height == 15
    assert g.origin[0] == pytest.approx(0.0) and g.origin[1] == pytest.approx(0.0)
    c, r = g.world_to_cell(2.55, 1.05)
    assert g.data[int(r), int(c)] >= 90
    c, r = g.world_to_cell(0.55, 0.55)
    assert g.data[int(r), int(c)] <= 10
    c, r = g.world_to_cell(1.5, 0.2)
    assert g.data[int(r), int(c)] == -1
    # a contribution placed at negative coordinates grows the map the other way
    g = merge([(a, (0, 0, 0)), (b, (-3.0, -1.0, 0.0))], 0.1)
    assert g.origin[0] == pytest.approx(-3.0) and g.origin[1] == pytest.approx(-1.0)


def test_rotation_and_resolution_change_place_cells_correctly():
    a = grid(np.zeros((20, 20), np.int8), res=0.05)        # 1 m x 1 m free
    d = np.full((10, 10), -1, np.int8)
    d[2, 7] = 100                                          # one occupied cell of B at 0.1 m
    b = Grid(d, 0.1, (0.2, 0.0, 0.3))
    pose = (0.5, 0.2, math.pi / 2)
    g = merge([(a, (0, 0, 0)), (b, pose)], 0.025)
    # where that cell's centre is in A's frame
    bx, by = b.cell_to_world(7.5, 2.5)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    gx, gy = pose[0] + c * bx - s * by, pose[1] + s * bx + c * by
    col, row = g.world_to_cell(gx, gy)
    assert g.data[int(row), int(col)] >= 90
    assert (g.data >= 65).sum() == pytest.approx(16, abs=6)   # a 0.1 m cell is ~4x4 at 0.025 m


def test_global_map_replaces_a_sources_contribution():
    gm = GlobalMap(1.0)
    gm.set("robot_0", grid([[0, 0]]))
    gm.set("robot_1", grid([[100, -1]]), (0, 0, 0))
    first = gm.render()
    gm.set("robot_1", grid([[0, 100]]), (0, 0, 0))   # teammate's map was updated
    second = gm.render()
    assert first.data[0, 0] == 50
    assert second.data[0, 0] < 10 and second.data[0, 1] == 50
    gm.remove("robot_1")
    assert gm.render().data.tolist() == [[5, 5]] or gm.render().data.max() <= 10


def test_all_unknown_inputs():
    g = merge([(grid(np.full((3, 3), -1)), (0, 0, 0))], 1.0)
    assert (g.data == -1).all()
    assert GlobalMap(0.1).render() is None
    with pytest.raises(ValueError):
        GlobalMap(0.0)


def test_seed_size_global_map():
    """Two 544x544 partial maps at 0.04 m into a ~3329x2177 global map at 0.01 m (the seed's
    size); how fast is measured by bench/align_merge, not here."""
    rng = np.random.default_rng(0)
    d = rng.choice(np.array([-1, 0, 100], np.int8), size=(544, 544), p=[0.3, 0.6, 0.1])
    a = Grid(d, 0.04)
    b = Grid(d.copy(), 0.04)
    pose = (11.5, -0.3, 0.2)
    g = merge([(a, (0, 0, 0)), (b, pose)], 0.01)
    assert g.width * g.height > 3000 * 2000
    known_a = np.count_nonzero(d >= 0) * 0.04 ** 2
    known = np.count_nonzero(g.data >= 0) * 0.01 ** 2
    assert 1.3 * known_a < known < 2.0 * known_a   # both maps, B beside A (about half overlapping)


def test_merge_maps_cli(tmp_path):
    a = Grid(np.zeros((20, 20), np.int8), 0.05, (-0.5, -0.5, 0.0))
    b = Grid(np.full((20, 20), 100, np.int8), 0.05, (0.0, 0.0, 0.0))
    save_map(a, str(tmp_path / "a.yaml"))
    save_map(b, str(tmp_path / "b.yaml"))
    env = dict(os.environ, PYTHONPATH=os.path.join(ROOT, "src"))
    p = subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "merge_maps"),
                        str(tmp_path / "a.yaml"), str(tmp_path / "b.yaml"), "--x", "0.5", "--y", "-0.5",
                        "--theta", "0", "--out", str(tmp_path / "m.yaml"), "--resolution", "0.05"],
                       capture_output=True, text=True, env=env, timeout=60)
    assert p.returncode == 0, p.stderr
    m = load_map(str(tmp_path / "m.yaml"))
    assert m.width == 40 and m.height == 20
    assert (m.data == 100).sum() == 400 and (m.data == 0).sum() == 400
    p = subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "merge_maps"),
                        str(tmp_path / "nope.yaml"), str(tmp_path / "b.yaml"), "--x", "1", "--y", "0",
                        "--theta", "0", "--out", str(tmp_path / "m2.yaml")],
                       capture_output=True, text=True, env=env, timeout=60)
    assert p.returncode != 0 and "nope.yaml" in p.stderr


def test_clear_bodies_frees_the_cells_a_body_covered():
    from mrslam.merge import clear_bodies
    d = np.full((40, 60), -1, np.int8)
    d[:, 30] = 100                                   # a wall at x = 30 cells (1.5 m + origin)
    d[20, 10] = 100                                  # a teammate's footprint at (0.525, 1.025)
    g = Grid(d, 0.05, (0.0, 0.0, 0.0))
    n = clear_bodies(g, [(0.5, 1.0), (0.55, 1.0)], 0.25)
    assert g.data[20, 10] == 0                       # the footprint is gone
    assert (g.data[:, 30] == 100).all()              # the wall 1 m away is untouched
    assert n >= 80                                   # ~pi * 5^2 cells per circle, overlapping
    ys, xs = np.nonzero(g.data == 0)
    cx, cy = g.cell_to_world(xs + 0.5, ys + 0.5)     # cell centres
    d0, d1 = np.hypot(cx - 0.5, cy - 1.0), np.hypot(cx - 0.55, cy - 1.0)
    assert np.all(np.minimum(d0, d1) <= 0.25 + 1e-6)  # only cells whose centre a body covered
    assert clear_bodies(g, [], 0.25) == 0


def test_output_size_limit_is_checked_before_allocating():
    from mrslam.merge import MAX_CELLS, MergeTooLargeError
    a = grid(np.zeros((10, 10)), res=0.1)
    # 10 km away at 0.1 m/cell: 1e5 x 10 cells, over a limit of 1e5; 1e9 km: would be 1e13 cells
    with pytest.raises(MergeTooLargeError, match=r"100010 x 10 cells .* limit of 100000 cells"):
        merge([(a, (0, 0, 0)), (a.copy(), (1e4, 0.0, 0.0))], 0.1, max_cells=100_000)
    with pytest.raises(MergeTooLargeError, match="limit of %d cells" % MAX_CELLS):
        merge([(a, (0, 0, 0)), (a.copy(), (1e12, 0.0, 0.0))], 0.1)
    with pytest.raises(MergeTooLargeError, match="0.0001 m/cell"):
        merge([(a, (0, 0, 0))], 1e-4)                      # 1 m at 0.1 mm/cell
    # absurd but finite: the cell indices would be infinite (no OverflowError, a short message)
    with pytest.raises(MergeTooLargeError, match=r"inf x inf cells") as e:
        merge([(a, (0, 0, 0))], 1e-310)
    assert len(str(e.value)) < 300
    with pytest.raises(MergeTooLargeError, match=r"1e\+301 x 10 cells"):
        merge([(a, (0, 0, 0)), (a.copy(), (1e300, 0.0, 0.0))], 0.1)
    # exactly at the limit is fine: two 10 x 10 side by side
    assert merge([(a, (0, 0, 0)), (a.copy(), (1.0, 0.0, 0.0))], 0.1, max_cells=200).data.shape == (10, 20)
    with pytest.raises(MergeTooLargeError):
        merge([(a, (0, 0, 0)), (a.copy(), (1.0, 0.0, 0.0))], 0.1, max_cells=199)
    gm = GlobalMap(0.1, max_cells=150)
    gm.set("a", a)
    assert gm.render().data.shape == (10, 10)
    gm.set("b", a.copy(), (1.0, 0.0, 0.0))
    with pytest.raises(MergeTooLargeError):
        gm.render()
    with pytest.raises(ValueError, match="finite"):
        gm.set("c", a.copy(), (float("nan"), 0.0, 0.0))
    with pytest.raises(ValueError):
        GlobalMap(0.1, max_cells=0)


NODE_CHECK = r'''
import sys, threading, types
import numpy as np
import rospy
rospy.rostime.set_rostime_initialized(True)
from mrslam import merge as mmerge
from mrslam.mapio import Grid
from mrslam.nodes.map_merger import MapMergerNode
from mrslam.relay import MapStart

class Pub:
    def __init__(self):
        self.msgs = []
    def publish(self, m):
        self.msgs.append(m)

errors = []
rospy.logerr = lambda msg, *a: errors.append(msg % a if a else msg)
node = MapMergerNode.__new__(MapMergerNode)
node._lock = threading.Lock()
node._dirty = False
node.clear_bodies = False
node._contrib_dirty = False           # no placed teammate to offer for relaying
node.map_start = MapStart()
node.global_frame = "robot_0/Global_map"
node.pub = Pub()
node._render_error_logged = None
node.global_map = mmerge.GlobalMap(0.05, frame_id=node.global_frame, max_cells=10_000)
own = Grid(np.zeros((20, 20), np.int8), 0.05)
node.global_map.set("robot_0", own)
node._dirty = True
node._on_timer(None)
assert len(node.pub.msgs) == 1, node.pub.msgs
first = node.pub.msgs[0]
assert (first.info.width, first.info.height) == (20, 20)
# a teammate placed 1 km away: 20020 x 20 cells, over the 10000-cell limit
node.global_map.set("robot_1", own.copy(), (1000.0, 0.0, 0.0))
node._dirty = True
node._on_timer(None)                      # must not raise
node._dirty = True
node._on_timer(None)                      # the same failure again: logged once
assert len(node.pub.msgs) == 1            # the latched global map stays the last one
assert len(errors) == 1, errors
assert "20020 x 20 cells" in errors[0] and "robot_1 20x20 at (1000.0 m, 0.0 m, 0.0 deg)" in errors[0], errors
assert "last one published stays" in errors[0]
# a better transform: the merge resumes
node.global_map.set("robot_1", own.copy(), (1.0, 0.0, 0.0))
node._dirty = True
node._on_timer(None)
assert len(node.pub.msgs) == 2 and node.pub.msgs[1].info.width == 40
print("ok")
'''


def test_merger_node_keeps_its_last_global_map_when_the_merge_is_too_large():
    p = run_with_devel(NODE_CHECK)
    assert p.returncode == 0 and p.stdout.strip().endswith("ok"), p.stdout + p.stderr
