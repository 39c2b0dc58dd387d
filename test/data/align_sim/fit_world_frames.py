"""Each SLAM map's frame in the world (the 'frame' entries of truth.json).

A coarse-to-fine dense search around the robot's start pose minimises the
mean distance (truncated at 0.15 m) of the map's wall cells to the world
map's walls; independent of mrslam.align.

    fit_world_frames.py WORLD ROBOT=MAP.yaml ...   e.g. arena2 robot_1=arena2_robot_1.yaml
"""
import math
import os
import sys

import cv2
import numpy as np
import yaml

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", ".."))
sys.path[:0] = [os.path.join(ROOT, "src")]
from mrslam.mapio import load_map  # noqa: E402


def starts(world):
    w = yaml.safe_load(open(os.path.join(ROOT, "worlds", "%s.world.yaml" % world)))
    return {r["prefix"]: (r["start"]["x"], r["start"]["y"], math.radians(r["start"]["theta_deg"])) for r in w["robots"]}

def walls_xy(g):
    rows, cols = np.nonzero(g.data >= 65)
    x, y = g.cell_to_world(cols + 0.5, rows + 0.5)
    return np.stack([x, y], 1)

def chamfer(dist, wg, pts, pose, trunc):
    c, s = math.cos(pose[2]), math.sin(pose[2])
    q = pts @ np.array([[c, -s], [s, c]]).T + pose[:2]
    col, row = wg.world_to_cell(q[:, 0], q[:, 1])
    ci, ri = np.floor(col).astype(int), np.floor(row).astype(int)
    ok = (ci >= 0) & (ci < wg.width) & (ri >= 0) & (ri < wg.height)
    d = np.full(len(q), trunc)
    d[ok] = np.minimum(dist[ri[ok], ci[ok]] * wg.resolution, trunc)
    return d.mean()

def wall_distance(wg):
    return cv2.distanceTransform(np.where(wg.data >= 65, 0, 255).astype(np.uint8), cv2.DIST_L2, 5)

def fit(wg, dist, g, start, trunc=0.15):
    pts = walls_xy(g)
    best = (1e9, np.array(start, float))
    for span_m, span_deg, st_m, st_deg in [(0.4, 5, 0.04, 0.5), (0.06, 0.75, 0.01, 0.1), (0.012, 0.12, 0.003, 0.02)]:
        c0 = best[1].copy()
        for dth in np.arange(-span_deg, span_deg + 1e-9, st_deg):
            for dx in np.arange(-span_m, span_m + 1e-9, st_m):
                for dy in np.arange(-span_m, span_m + 1e-9, st_m):
                    pose = c0 + [dx, dy, math.radians(dth)]
                    v = chamfer(dist, wg, pts, pose, trunc)
                    if v < best[0]:
                        best = (v, pose)
    return best

if __name__ == "__main__":
    world = sys.argv[1]
    wg = load_map(os.path.join(ROOT, "worlds", "%s.yaml" % world))
    st = starts(world)
    dist = wall_distance(wg)
    for arg in sys.argv[2:]:
        r, path = arg.split("=")
        g = load_map(path)
        v0 = chamfer(dist, wg, walls_xy(g), np.array(st[r]), 0.15)
        v, pose = fit(wg, dist, g, st[r])
        print("%s: start %s chamfer %.3f m; fitted %.5f %.5f %.5f (%.2f deg) chamfer %.3f m (d %.3f m, %.2f deg)" % (
            r, st[r], v0, pose[0], pose[1], pose[2], math.degrees(pose[2]), v,
            math.hypot(pose[0] - st[r][0], pose[1] - st[r][1]), math.degrees(pose[2] - st[r][2])), flush=True)
