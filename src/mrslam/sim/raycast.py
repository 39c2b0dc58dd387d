"""Vectorised 2D ray casting against an occupancy grid and against circles.

No ROS. Coordinates are metres in the grid's (map) frame, angles radians.

Grid beams (``GridRayCaster.cast``) are exact against the obstacle cell
squares (the same answer as a cell-by-cell DDA traversal, up to floating
point), computed without marching along beams. Once per world the sides
between obstacle cells and free cells ("faces") are merged into maximal
axis-aligned segments (a few dozen to a few hundred for drawn worlds); a
beam from free space can only enter an obstacle by crossing a face from its
free side. Per scan, the faces on the origin's free side and within range
get the beam index interval they subtend (bearings of their end points),
each (face, beam) pair gets an exact ray/line intersection, and every beam
keeps its nearest hit (``np.minimum.at``, a z-buffer). There is no Python
loop over beams, steps or faces.

Cells count as obstacles when their occupancy is >= ``occupied_min``
(default 50 %); free and unknown (-1) cells are transparent to beams and
robots. A beam that leaves the map sees nothing.

Circles (``ray_circles``): exact ray/circle intersection, used for the other
robots' bodies.
"""

import math

import numpy as np


class GridRayCaster:
    """Precomputed ray caster for one occupancy grid.

    Args:
        grid: a ``mrslam.mapio.Grid`` (its origin yaw must be 0).
        occupied_min: occupancy [%] from which a cell blocks beams and robots.

    Attributes:
        occupied: bool (height, width), True where a cell is an obstacle.
        n_faces: number of merged obstacle faces (cost driver of ``cast``).
    """

    _PAD = 2

    def __init__(self, grid, occupied_min=50):
        if abs(grid.origin[2]) > 1e-9:
            raise ValueError("GridRayCaster: map origin yaw must be 0, got %r" % grid.origin[2])
        self.grid = grid
        self.res = float(grid.resolution)
        self.ox, self.oy = float(grid.origin[0]), float(grid.origin[1])
        self.height, self.width = grid.data.shape
        self.occupied = grid.data >= occupied_min
        # Padded layout with a ring of _PAD cells that counts as "outside".
        P = self._PAD
        H, W = self.height + 2 * P, self.width + 2 * P
        self._W, self._H = W, H
        kind = np.zeros((H, W), dtype=np.int8)  # 0 free, 1 obstacle, 2 outside
        kind[:P, :] = kind[-P:, :] = kind[:, :P] = kind[:, -P:] = 2
        kind[P:-P, P:-P][self.occupied] = 1
        self._kind2d = kind
        self._kind = kind.ravel()
        # Summed-area table of blocked cells (obstacles + outside) for O(1)
        # "is this box empty" tests in circle_free().
        sat = np.zeros((H + 1, W + 1), dtype=np.int64)
        sat[1:, 1:] = np.cumsum(np.cumsum(kind != 0, axis=0), axis=1)
        self._sat = sat
        self._build_faces()

    def _build_faces(self):
        """Merge the free/obstacle cell sides into maximal axis-aligned segments.

        A face is a side between an obstacle cell and a free (or unknown)
        cell of the map; a beam from free space can only enter an obstacle
        by crossing one, moving from the free side into the obstacle.
        ``_sign`` is the sign the beam's direction must have across the face.
        """
        occ = self.occupied
        H, W = occ.shape
        free = np.zeros((H + 2, W + 2), dtype=bool)
        free[1:-1, 1:-1] = ~occ
        res, ox, oy = self.res, self.ox, self.oy
        vert, pos, lo, hi, sign = [], [], [], [], []

        def runs(mask):
            """Runs of True along axis 1: (row, first, last) index arrays."""
            m = np.zeros((mask.shape[0], mask.shape[1] + 2), dtype=np.int8)
            m[:, 1:-1] = mask
            d = np.diff(m, axis=1)
            sr, sc = np.nonzero(d == 1)
            _, ec = np.nonzero(d == -1)
            return sr, sc, ec - 1

        # Vertical faces (x = const), runs along each column: west sides
        # (crossed moving +x) and east sides (crossed moving -x).
        for nb, offset, sg in ((free[1:-1, :-2], 0, 1.0), (free[1:-1, 2:], 1, -1.0)):
            col, r0, r1 = runs((occ & nb).T)
            vert.append(np.ones(col.size, bool))
            pos.append(ox + (col + offset) * res)
            lo.append(oy + r0 * res)
            hi.append(oy + (r1 + 1) * res)
            sign.append(np.full(col.size, sg))
        # Horizontal faces (y = const), runs along each row: south and north sides.
        for nb, offset, sg in ((free[:-2, 1:-1], 0, 1.0), (free[2:, 1:-1], 1, -1.0)):
            row, c0, c1 = runs(occ & nb)
            vert.append(np.zeros(row.size, bool))
            pos.append(oy + (row + offset) * res)
            lo.append(ox + c0 * res)
            hi.append(ox + (c1 + 1) * res)
            sign.append(np.full(row.size, sg))
        self._vert = np.concatenate(vert)
        self._pos = np.concatenate(pos)
        self._lo = np.concatenate(lo)
        self._hi = np.concatenate(hi)
        self._sign = np.concatenate(sign)
        self.n_faces = int(self._vert.size)

    # ------------------------------------------------------------------ helpers
    def _to_padded_cells(self, x, y):
        P = self._PAD
        return ((np.asarray(x, float) - self.ox) / self.res + P,
                (np.asarray(y, float) - self.oy) / self.res + P)

    def _inside_padded(self, cx, cy):
        P = self._PAD
        return (cx >= P) & (cx < self.width + P) & (cy >= P) & (cy < self.height + P)

    def is_inside(self, x, y):
        """True where (x, y) [m] lies inside the map rectangle."""
        return self._inside_padded(*self._to_padded_cells(x, y))

    def is_occupied(self, x, y):
        """True where (x, y) [m] is in an obstacle cell (False outside the map)."""
        cx, cy = self._to_padded_cells(x, y)
        inside = self._inside_padded(cx, cy)
        ix = np.clip(np.floor(cx).astype(np.int64), 0, self._W - 1)
        iy = np.clip(np.floor(cy).astype(np.int64), 0, self._H - 1)
        return inside & (self._kind[iy * self._W + ix] == 1)

    def circle_free(self, x, y, radius):
        """True if a disc of ``radius`` [m] at (x, y) is inside the map and overlaps no obstacle cell.

        Exact against the cell squares (the map border counts as a wall).
        """
        P = self._PAD
        cx, cy = (x - self.ox) / self.res + P, (y - self.oy) / self.res + P
        if not (P <= cx < self.width + P and P <= cy < self.height + P):
            return False
        r = radius / self.res
        # Cells the disc can touch: the bounding box (clipped to the padding).
        x0, x1 = max(int(math.floor(cx - r)), 0), min(int(math.floor(cx + r)), self._W - 1)
        y0, y1 = max(int(math.floor(cy - r)), 0), min(int(math.floor(cy + r)), self._H - 1)
        sat = self._sat
        if sat[y1 + 1, x1 + 1] - sat[y0, x1 + 1] - sat[y1 + 1, x0] + sat[y0, x0] == 0:
            return True
        iys, ixs = np.nonzero(self._kind2d[y0:y1 + 1, x0:x1 + 1])
        ixs, iys = ixs + x0, iys + y0
        ddx = np.maximum(np.maximum(ixs - cx, cx - (ixs + 1)), 0.0)
        ddy = np.maximum(np.maximum(iys - cy, cy - (iys + 1)), 0.0)
        return bool(np.min(ddx * ddx + ddy * ddy) >= r * r)

    def walls_between(self, x0, y0, x1, y1):
        """Number of obstacles the straight segment (x0, y0) -> (x1, y1) [m] enters.

        Counts the crossings of obstacle faces from their free side, e.g.
        for a multi-wall radio path-loss model; 0 means line of sight. A
        segment starting inside an obstacle does not count that one.
        """
        dx, dy = x1 - x0, y1 - y0
        if dx == 0.0 and dy == 0.0:
            return 0
        vert = self._vert
        c = np.where(vert, x0, y0)
        e = np.where(vert, y0, x0)
        d_across = np.where(vert, dx, dy)
        d_along = np.where(vert, dy, dx)
        across = self._pos - c
        with np.errstate(divide="ignore", invalid="ignore"):
            t = across / d_across  # segment parameter in [0, 1]
        u = e + t * d_along
        hit = (self._sign * across > 0) & (t > 0) & (t <= 1) & (u >= self._lo) & (u <= self._hi)
        return int(np.count_nonzero(hit))

    def line_of_sight(self, x0, y0, x1, y1):
        """True if the segment between the two points [m] enters no obstacle."""
        return self.walls_between(x0, y0, x1, y1) == 0

    # --------------------------------------------------------------- ray casting
    def cast(self, x, y, angle_min, angle_increment, n, range_max):
        """Cast ``n`` beams from (x, y) [m] at angles ``angle_min + i * angle_increment``.

        Angles are in radians in the map frame. Exact against the obstacle
        cell squares (up to floating point).

        Returns:
            float64 array of n ranges [m] to the first obstacle cell; ``inf``
            where nothing is hit within ``range_max`` [m]. From inside an
            obstacle cell every beam returns 0.
        """
        n = int(n)
        out = np.full(n, np.inf)
        if n <= 0:
            return out
        inc = float(angle_increment)
        if inc <= 0:
            raise ValueError("angle_increment must be > 0, got %r" % inc)
        x, y = float(x), float(y)
        P = self._PAD
        ix, iy = int(math.floor((x - self.ox) / self.res)) + P, int(math.floor((y - self.oy) / self.res)) + P
        if 0 <= ix < self._W and 0 <= iy < self._H and self._kind2d[iy, ix] == 1:
            return np.zeros(n)
        # Faces that beams from here can cross (origin on their free side)
        # and that come within range. "across": signed distance from the
        # origin to the face's line; lo/hi: the face's extent along its line,
        # relative to the origin.
        vert = self._vert
        c = np.where(vert, x, y)
        e = np.where(vert, y, x)
        across = self._pos - c
        keep = self._sign * across > 0
        along = np.clip(e, self._lo, self._hi) - e
        keep &= across * across + along * along <= range_max * range_max
        idx = np.nonzero(keep)[0]
        if idx.size == 0:
            return out
        vert, across, e = vert[idx], across[idx], e[idx]
        lo, hi = self._lo[idx] - e, self._hi[idx] - e
        # Bearings of the face end points from the scan's bisector.
        mid = 0.5 * (n - 1)
        half = inc * mid
        amid = angle_min + half
        cb, sb = math.cos(amid), math.sin(amid)
        ex = np.concatenate([np.where(vert, across, lo), np.where(vert, across, hi)])
        ey = np.concatenate([np.where(vert, lo, across), np.where(vert, hi, across)])
        b = np.arctan2(ey * cb - ex * sb, ex * cb + ey * sb)
        m = idx.size
        bl, bh = np.minimum(b[:m], b[m:]), np.maximum(b[:m], b[m:])
        seg = np.arange(m)
        # A face subtends less than pi; end bearings more than pi apart mean
        # it straddles the +-pi cut behind the scan: split it in two.
        cut = bh - bl > math.pi
        if cut.any():
            k = int(cut.sum())
            seg = np.concatenate([seg, seg[cut]])
            bl, bh = (np.concatenate([np.where(cut, bh, bl), np.full(k, -math.pi)]),
                      np.concatenate([np.where(cut, math.pi, bh), bl[cut]]))
        if half + 1e-4 >= math.pi:
            # Scans of about 2 pi or more: beams past +-pi see the same faces.
            k = seg.size
            seg = np.concatenate([seg, seg, seg])
            shift = np.concatenate([np.zeros(k), np.full(k, 2 * math.pi), np.full(k, -2 * math.pi)])
            bl = np.concatenate([bl, bl, bl]) + shift
            bh = np.concatenate([bh, bh, bh]) + shift
        # Beam index range of each face, widened a little against rounding;
        # the exact intersection test below decides.
        first = np.maximum(np.ceil((bl - 1e-9) / inc + mid), 0).astype(np.int64)
        last = np.minimum(np.floor((bh + 1e-9) / inc + mid), n - 1).astype(np.int64)
        cnt = np.maximum(last - first + 1, 0)
        total = int(cnt.sum())
        if total == 0:
            return out
        # Expand to (face, beam) pairs and intersect each beam with its face's line.
        which = np.repeat(np.arange(cnt.size), cnt)
        beam = np.arange(total) - (np.cumsum(cnt) - cnt)[which] + first[which]
        f = seg[which]
        a = angle_min + inc * np.arange(n)
        dx, dy = np.cos(a), np.sin(a)
        v = vert[f]
        d_across = np.where(v, dx[beam], dy[beam])
        d_along = np.where(v, dy[beam], dx[beam])
        with np.errstate(divide="ignore", invalid="ignore"):
            t = across[f] / d_across
        u = t * d_along
        ok = (t > 0) & (t <= range_max) & (u >= lo[f]) & (u <= hi[f])
        np.minimum.at(out, beam[ok], t[ok])
        return out


def ray_circles(x, y, angles, centers, radii):
    """Range [m] from (x, y) along each angle to the nearest of several circles.

    Args:
        x, y: ray origin [m].
        angles: beam directions [rad], array of n.
        centers: (k, 2) circle centres [m].
        radii: k radii [m].

    Returns:
        n ranges; ``inf`` where a beam misses every circle. A circle that
        contains the origin is ignored (a robot does not see itself).
    """
    angles = np.asarray(angles, dtype=np.float64)
    out = np.full(angles.size, np.inf)
    centers = np.asarray(centers, dtype=np.float64).reshape(-1, 2)
    radii = np.broadcast_to(np.asarray(radii, dtype=np.float64), (centers.shape[0],))
    for (cx, cy), r in zip(centers, radii):
        _ray_circle_into(out, x, y, np.cos(angles), np.sin(angles), cx, cy, r)
    return out


def _ray_circle_into(out, x, y, dx, dy, cx, cy, r):
    ex, ey = cx - x, cy - y
    q = ex * ex + ey * ey - r * r
    if q <= 0.0:
        return
    b = dx * ex + dy * ey
    disc = b * b - q
    hit = (disc >= 0.0) & (b > 0.0)
    if not hit.any():
        return
    sel = np.nonzero(hit)[0]
    t = b[sel] - np.sqrt(disc[sel])
    out[sel] = np.minimum(out[sel], t)


def ray_circles_uniform(x, y, angle_min, angle_increment, n, centers, radii, range_max=math.inf):
    """``ray_circles`` for the beams ``angle_min + i * angle_increment``, i < n.

    Only the beams within each circle's angular extent are tested, so the
    cost is independent of n for small or distant circles.
    """
    out = np.full(int(n), np.inf)
    inc = float(angle_increment)
    mid = 0.5 * (n - 1)
    amid = angle_min + inc * mid
    for (cx, cy), r in zip(np.asarray(centers, float).reshape(-1, 2),
                           np.broadcast_to(np.asarray(radii, float), (len(centers),))):
        ex, ey = cx - x, cy - y
        d = math.hypot(ex, ey)
        if d <= r or d - r > range_max:
            continue
        half = math.asin(r / d) + 1e-9
        rel = (math.atan2(ey, ex) - amid + math.pi) % (2.0 * math.pi) - math.pi
        if half >= math.pi / 2 or inc * mid + half >= math.pi - 1e-6:
            idx = np.arange(int(n))  # near or wide scans: test all beams
        else:
            lo = max(int(math.ceil((rel - half) / inc + mid)), 0)
            hi = min(int(math.floor((rel + half) / inc + mid)), int(n) - 1)
            if hi < lo:
                continue
            idx = np.arange(lo, hi + 1)
        a = angle_min + inc * idx
        sub = np.full(idx.size, np.inf)
        _ray_circle_into(sub, x, y, np.cos(a), np.sin(a), cx, cy, r)
        out[idx] = np.minimum(out[idx], sub)
    return out
