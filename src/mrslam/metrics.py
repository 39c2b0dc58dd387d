"""Map quality against a known world (ROS-free): coverage, accuracy, footprints.

All comparisons happen on the world's lattice: a robot's map is first
resampled into the world frame through the pose of its map frame in the world
(for a SLAM map that starts at the robot's start pose, that pose is the start
pose). Definitions:

* coverage: fraction of the reference free cells (the world's free space, or
  the part of it the team observed) that the map knows as free;
* occupied precision (within ``tol`` cells of the coarser of the two
  resolutions): fraction of the map's occupied cells within that distance of
  a world wall; recall: fraction of the reference walls (observed walls)
  within that distance of a map wall;
* free IoU: |map free ∩ world free| / |map free ∪ reference free|;
* free outside: fraction of the map's free cells farther than ``tol + 1``
  cells from any world free cell (free space inside obstacles or beyond the
  outer walls: what beams through walls, e.g. spurious no-returns, leave);
* footprint cells: map occupied cells farther than ``tol + 1`` cells from any
  wall that lie on a teammate's body along its true trajectory: a teammate
  mapped as an obstacle.
"""

import math

import cv2
import numpy as np

from mrslam.geometry import between
from mrslam.mapio import Grid

OCC, FREE_MAX = 65, 19


def resample_to(grid, pose, ref):
    """``grid`` (whose map frame sits at ``pose`` in ref's frame) on ref's lattice (nearest)."""
    def mat(x, y, th):
        c, s = math.cos(th), math.sin(th)
        return np.array([[c, -s, x], [s, c, y], [0, 0, 1.0]])
    t_out = mat(*ref.origin) @ np.diag([ref.resolution, ref.resolution, 1.0])
    t_out[:2, 2] += (t_out[:2, :2] @ np.array([0.5, 0.5]))
    t_src = mat(*pose) @ mat(*grid.origin) @ np.diag([grid.resolution, grid.resolution, 1.0])
    m = np.linalg.inv(t_src) @ t_out
    m[:2, 2] -= 0.5
    src = (grid.data.astype(np.int16) + 1).astype(np.uint8)   # 0 unknown, 1..101 known
    out = cv2.warpAffine(src, m[:2], (ref.width, ref.height),
                         flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
                         borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    return Grid(out.astype(np.int16) - 1, ref.resolution, ref.origin)


def _near(mask, tol):
    """Cells within ``tol`` cells (Chebyshev) of a True cell of mask."""
    if tol <= 0:
        return mask.copy()
    k = np.ones((2 * tol + 1, 2 * tol + 1), np.uint8)
    return cv2.dilate(mask.astype(np.uint8), k) > 0


def observed_from_scans(world, scans):
    """Reference cells the team saw: (free mask, wall mask) on the world lattice.

    Args:
        world: the world Grid.
        scans: iterable of (x, y, angles ndarray, ranges ndarray, range_max), laser poses
            in the world frame. REP 117: +inf is no return (free out to range_max); -inf
            (closer than range_min) and NaN (invalid) observe nothing.
    """
    # each scan's free space is the star-shaped polygon of the laser and its beam end points
    # (no-return beams end at range_max): filled on the world lattice in one call per scan
    free8 = np.zeros(world.data.shape, np.uint8)
    wall = np.zeros(world.data.shape, bool)
    for x, y, ang, rng, rmax in scans:
        rng = np.asarray(rng, float)
        keep = ~(np.isnan(rng) | np.isneginf(rng))
        ang, rng = np.asarray(ang, float)[keep], rng[keep]
        r = np.where(np.isfinite(rng), np.minimum(rng, rmax), rmax)
        px = np.concatenate(([x], x + np.cos(ang) * r))
        py = np.concatenate(([y], y + np.sin(ang) * r))
        c, rr = world.world_to_cell(px, py)
        poly = np.round(np.stack([c - 0.5, rr - 0.5], 1) * 16).astype(np.int32)
        cv2.fillPoly(free8, [poly], 1, lineType=cv2.LINE_8, shift=4)
        hit = np.isfinite(rng) & (rng <= rmax)
        c, rr = world.world_to_cell(x + np.cos(ang[hit]) * rng[hit], y + np.sin(ang[hit]) * rng[hit])
        c, rr = np.floor(c).astype(int), np.floor(rr).astype(int)
        ok = (c >= 0) & (rr >= 0) & (c < world.width) & (rr < world.height)
        wall[rr[ok], c[ok]] = True
    free = free8 > 0
    world_occ = world.data >= OCC
    free &= ~world_occ
    wall = _near(wall, 1) & world_occ
    return free, wall


def map_scores(world, grid, pose, observed_free=None, observed_wall=None, tol=1,
               teammate_paths=()):
    """Scores of ``grid`` (map frame at ``pose`` in the world) against the world Grid.

    Args:
        observed_free, observed_wall: reference masks (default: the whole world).
        teammate_paths: [(radius, [(x, y), ...]), ...] true trajectories of the
            other robots, for footprint detection.
    Returns: dict of coverage, occ_precision, occ_recall, free_iou, free_outside, footprint_cells.
    """
    m = resample_to(grid, pose, world).data
    # "within one cell" is measured in cells of the coarser map, on the world's lattice
    tol = int(math.ceil(tol * max(grid.resolution, world.resolution) / world.resolution - 1e-9))
    world_occ = world.data >= OCC
    world_free = (world.data >= 0) & (world.data <= FREE_MAX)
    ref_free = world_free if observed_free is None else observed_free
    ref_wall = world_occ if observed_wall is None else observed_wall
    map_occ = m >= OCC
    map_free = (m >= 0) & (m <= FREE_MAX)
    near_world_wall = _near(world_occ, tol)
    near_map_wall = _near(map_occ, tol)
    n_occ = int(map_occ.sum())
    precision = float((map_occ & near_world_wall).sum() / n_occ) if n_occ else 0.0
    n_ref_wall = int(ref_wall.sum())
    recall = float((ref_wall & near_map_wall).sum() / n_ref_wall) if n_ref_wall else 0.0
    n_ref_free = int(ref_free.sum())
    coverage = float((map_free & ref_free).sum() / n_ref_free) if n_ref_free else 0.0
    n_map_free = int(map_free.sum())
    outside = float((map_free & ~_near(world_free, tol + 1)).sum() / n_map_free) if n_map_free else 0.0
    union = int((map_free | ref_free).sum())
    iou = float((map_free & world_free).sum() / union) if union else 0.0
    footprint = 0
    if teammate_paths:
        body = np.zeros(world.data.shape, np.uint8)
        for radius, path in teammate_paths:
            rc = max(1, int(round(radius / world.resolution)))
            for x, y in path:
                c, r = world.world_to_cell(x, y)
                cv2.circle(body, (int(c), int(r)), rc, 1, -1)
        stray = map_occ & ~_near(world_occ, tol + 1)
        footprint = int((stray & (body > 0)).sum())
    return {"coverage": coverage, "occ_precision": precision, "occ_recall": recall,
            "free_iou": iou, "free_outside": outside, "footprint_cells": footprint}


def transform_error(estimated, truth):
    """(translation [m], rotation [deg]) between two (x, y, theta) transforms."""
    d = between(truth, estimated)
    return math.hypot(d[0], d[1]), abs(math.degrees(d[2]))
