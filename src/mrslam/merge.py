"""Fusion of occupancy grids into one global map (ROS-free).

Every contribution is turned into log-odds evidence (unknown cells carry
none), warped into the global frame by its transform with nearest-neighbour
interpolation (cv2.warpAffine) and summed. The global cell is unknown where
no contribution knows it, else 100 * sigmoid(sum): known beats unknown,
agreeing evidence reinforces (two 'occupied' give a higher value than one),
conflicts are resolved by the weight of the evidence, never by draw order
(the sum commutes). The global grid grows to fit the known cells of every
contribution; its lattice is anchored at the first contribution's origin.

The global grid is sized before anything is allocated: one larger than
``max_cells`` (default :data:`MAX_CELLS`) raises :class:`MergeTooLargeError`
(a transform kilometres off, or a far too fine resolution, would otherwise
allocate tens of GiB).
"""

import math

import cv2
import numpy as np

from mrslam.mapio import Grid

LOGIT_CLIP = 0.95   # cell probabilities are clipped to [1 - c, c] before the logit
# Largest global map rendered [cells]: about 7 times the seed's 3329 x 2177 global map (7.2 M
# cells), e.g. 350 x 350 m at 0.05 m/cell; rendering it takes about 15 bytes per cell (0.75 GB).
MAX_CELLS = 50_000_000


class MergeTooLargeError(ValueError):
    """The global map would exceed the cell limit (the message gives its size and the limit)."""


def _logodds(data, clip=LOGIT_CLIP):
    """float32 log-odds of an int8 grid (-1 -> 0: no evidence)."""
    p = np.clip(data.astype(np.float32) / 100.0, 1.0 - clip, clip)
    lo = np.log(p / (1.0 - p)).astype(np.float32)
    lo[data < 0] = 0.0
    return lo


def _pose_mat(x, y, th):
    c, s = math.cos(th), math.sin(th)
    return np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])


def _known_corners(grid):
    """Corners (in the grid's map frame) of the bounding box of its known cells."""
    rows, cols = np.nonzero(np.any(grid.data >= 0, axis=1))[0], np.nonzero(np.any(grid.data >= 0, axis=0))[0]
    if len(rows) == 0:
        return None
    c0, c1, r0, r1 = cols[0], cols[-1] + 1, rows[0], rows[-1] + 1
    x, y = grid.cell_to_world(np.array([c0, c1, c1, c0]), np.array([r0, r0, r1, r1]))
    return np.stack([x, y], 1)


class GlobalMap:
    """Accumulates several robots' grids into one global map.

    Contributions are kept per source (``set(source, grid, pose)`` replaces
    that source's previous grid), so a teammate's growing map is never
    counted twice; ``render()`` fuses the current set.

    Args:
        resolution: output resolution [m/cell].
        clip: probabilities are clipped to [1-clip, clip] before the logit.
        padding_m: margin around the contributions [m].
        max_cells: largest global map rendered; ``render()`` raises MergeTooLargeError beyond.
    """

    def __init__(self, resolution, clip=LOGIT_CLIP, padding_m=0.0, frame_id="map", max_cells=MAX_CELLS):
        if not (math.isfinite(resolution) and resolution > 0):
            raise ValueError("resolution must be > 0, got %r" % resolution)
        if not max_cells >= 1:
            raise ValueError("max_cells must be >= 1, got %r" % (max_cells,))
        self.resolution = float(resolution)
        self.max_cells = max_cells
        self.clip = clip
        self.padding_m = padding_m
        self.frame_id = frame_id
        self.sources = {}   # source -> (grid, (x, y, theta) of its map frame in the global frame)
        self._order = []

    def set(self, source, grid, pose=(0.0, 0.0, 0.0)):
        """Add or replace the grid of ``source``; ``pose`` = its map frame in the global frame."""
        pose = tuple(float(v) for v in pose)
        if len(pose) != 3 or not all(math.isfinite(v) for v in pose):
            raise ValueError("pose of %r must be 3 finite numbers (x, y, theta), got %r" % (source, pose))
        if source not in self.sources:
            self._order.append(source)
        self.sources[source] = (grid, pose)

    def remove(self, source):
        self.sources.pop(source, None)
        if source in self._order:
            self._order.remove(source)

    def render(self):
        """The fused global Grid (None if there is no contribution).

        Raises:
            MergeTooLargeError: the global map would have more than ``max_cells`` cells (nothing
                is allocated then).
        """
        items = [self.sources[s] for s in self._order]
        if not items:
            return None
        return _fuse(items, self.resolution, self.clip, self.padding_m, self.frame_id, self.max_cells)


def _fuse(items, res, clip, padding_m, frame_id, max_cells=MAX_CELLS):
    corners = []
    for grid, pose in items:
        k = _known_corners(grid)
        if k is not None:
            m = _pose_mat(*pose)
            corners.append(k @ m[:2, :2].T + m[:2, 2])
    # lattice anchored at the first contribution's origin (in the global frame)
    g0, p0 = items[0]
    ax, ay = (_pose_mat(*p0) @ np.array([g0.origin[0], g0.origin[1], 1.0]))[:2]
    if not corners:
        return Grid(np.full((1, 1), -1, np.int8), res, (ax, ay, 0.0), frame_id)
    pts = np.concatenate(corners)
    lo = pts.min(0) - padding_m
    hi = pts.max(0) + padding_m

    def too_large(w, h):
        n = lambda v: "%d" % v if abs(v) < 1e12 else "%.3g" % v
        return MergeTooLargeError(
            "the global map would be %s x %s cells (%.6g x %.6g m at %.3g m/cell), more than the limit of %d "
            "cells: check the transforms (x, y, theta) and the resolution"
            % (n(w), n(h), (hi[0] - lo[0]), (hi[1] - lo[1]), res, max_cells))
    # absurd but finite inputs (a transform 1e308 m away, a resolution of 1e-310) give
    # non-finite cell indices: refused before they are rounded
    wf, hf = (hi[0] - ax) / res, (hi[1] - ay) / res
    lf, bf = (lo[0] - ax) / res, (lo[1] - ay) / res
    if not all(math.isfinite(v) for v in (wf, hf, lf, bf)):
        raise too_large((hi[0] - lo[0]) / res, (hi[1] - lo[1]) / res)
    c0 = math.floor(lf + 1e-9)
    r0 = math.floor(bf + 1e-9)
    c1 = math.ceil(wf - 1e-9)
    r1 = math.ceil(hf - 1e-9)
    w, h = max(1, c1 - c0), max(1, r1 - r0)
    if w * h > max_cells:
        raise too_large(w, h)
    ox, oy = ax + c0 * res, ay + r0 * res
    total = np.zeros((h, w), np.float32)
    known = np.zeros((h, w), np.uint8)
    for grid, pose in items:
        # output cell (col, row) -> global metres -> grid map frame -> grid cell
        t_out = np.array([[res, 0, ox + 0.5 * res], [0, res, oy + 0.5 * res], [0, 0, 1.0]])
        t_grid = _pose_mat(*pose) @ _pose_mat(*grid.origin)
        t_cell = np.diag([1.0 / grid.resolution, 1.0 / grid.resolution, 1.0])
        m = t_cell @ np.linalg.inv(t_grid) @ t_out
        m[:2, 2] -= 0.5  # cell centres at integer coordinates for OpenCV
        aff = m[:2].astype(np.float64)
        flags = cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP
        lo_img = _logodds(grid.data, clip)
        total += cv2.warpAffine(lo_img, aff, (w, h), flags=flags, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        known |= cv2.warpAffine((grid.data >= 0).astype(np.uint8), aff, (w, h), flags=flags,
                                borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    # 100 * sigmoid(total), rounded; unknown where no contribution knows the cell
    out = np.empty((h, w), np.float32)
    np.negative(total, out=out)
    np.exp(out, out=out)
    out += 1.0
    np.divide(100.0, out, out=out)
    data = np.rint(out).astype(np.int8)
    data[known == 0] = -1
    return Grid(data, res, (ox, oy, 0.0), frame_id)


def merge(grids_with_transforms, resolution, clip=LOGIT_CLIP, padding_m=0.0, max_cells=MAX_CELLS):
    """Fuse [(grid, (x, y, theta)), ...] into one Grid at ``resolution``.

    Each (x, y, theta) is the pose of that grid's map frame in the global
    frame (identity for the own map; an alignment result for a teammate's).
    Raises MergeTooLargeError (before allocating) beyond ``max_cells`` cells.
    """
    gm = GlobalMap(resolution, clip, padding_m, max_cells=max_cells)
    for i, (grid, pose) in enumerate(grids_with_transforms):
        gm.set(i, grid, pose)
    return gm.render()


def clear_bodies(grid, centres, radius):
    """Mark free, in place, every cell of ``grid`` whose centre lies within ``radius`` [m] of one
    of ``centres`` ([(x, y), ...] in the grid's frame): where a robot's body has been there is no
    static obstacle (costmap_2d's footprint clearing). Returns the number of cells changed.
    """
    if len(centres) == 0 or not (radius > 0):
        return 0
    pts = np.asarray(centres, np.float64).reshape(-1, 2)
    c, r = grid.world_to_cell(pts[:, 0], pts[:, 1])
    c, r = np.atleast_1d(c) - 0.5, np.atleast_1d(r) - 0.5     # in cell-centre index units
    rc = radius / grid.resolution
    k = int(math.ceil(rc))
    mask = np.zeros(grid.data.shape, bool)
    for cx, cy in zip(c, r):
        i0, i1 = max(0, int(math.floor(cx - k))), min(grid.width, int(math.ceil(cx + k)) + 1)
        j0, j1 = max(0, int(math.floor(cy - k))), min(grid.height, int(math.ceil(cy + k)) + 1)
        if i0 >= i1 or j0 >= j1:
            continue
        ii, jj = np.meshgrid(np.arange(i0, i1), np.arange(j0, j1))
        mask[j0:j1, i0:i1] |= (ii - cx) ** 2 + (jj - cy) ** 2 <= rc * rc + 1e-6
    hit = mask & (grid.data != 0)
    grid.data[hit] = 0
    return int(hit.sum())
