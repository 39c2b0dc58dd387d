"""Vectorised 2D ray casting against an occupancy grid and against circles.

No ROS. All coordinates are metres in the grid's (map) frame unless a name
says ``cells``.

Grid rays (``GridRayCaster``) use *sphere tracing* on a Euclidean distance
transform precomputed once per world: a beam advances by a step that is a
guaranteed lower bound of the distance to the nearest occupied cell square,
so it never jumps over an obstacle; near obstacles the step shrinks to half a
cell. The first sample inside an occupied cell is then refined by bisection
and an exact ray/cell-square (slab) entry test, so ranges are accurate to a
small fraction of a cell (a beam may miss a corner sliver thinner than about
a quarter cell). Beams that stay close to a wall for a long way (grazing)
are finished by dense half-cell sampling.

Cells count as obstacles when their occupancy is >= ``occupied_min``
(default 50 %); free and unknown (-1) cells are transparent. Beams leaving
the map see nothing (no hit).

Circles (``ray_circles``): exact ray/circle intersection, used for the other
robots' bodies.
"""

"""Vectorised 2D ray casting against an occupancy grid and against circles.

No ROS. Coordinates are metres in the grid's (map) frame, angles radians.

Grid beams (``GridRayCaster.cast``) are exact against the obstacle cell
squares, by *rasterising obstacles into the scan* instead of marching along
beams: once per world we list the boundary obstacle cells (obstacle cells
with a free 4-neighbour; a beam coming from free space can only enter an
obstacle through one) sorted into 1 m tiles. Per scan, the boundary cells
within range are projected to beam indices (the angular extent of each cell's
circumscribed circle), every (cell, beam) pair gets an exact ray/square slab
test, and each beam keeps its nearest hit (``np.minimum.at``, a z-buffer).
The cost grows with the number of boundary cells in range (a few thousand in
the bundled worlds), not with the range or the resolution of the beams'
march, and there is no Python loop over beams or steps.

Cells count as obstacles when their occupancy is >= ``occupied_min``
(default 50 %); free and unknown (-1) cells are transparent to beams and
robots. A beam that leaves the map sees nothing.

Circles (``ray_circles``): exact ray/circle intersection, used for the other
robots' bodies.
"""

import math

import numpy as np

def _atan2(y, x):
    """Vectorised atan2 (|error| <= 1e-5 rad), several times faster than np.arctan2."""
    ax, ay = np.abs(x), np.abs(y)
    mx = np.maximum(ax, ay)
    a = np.minimum(ax, ay) / np.where(mx > 0, mx, 1.0)
    s = a * a
    # Abramowitz & Stegun 4.4.49 minimax polynomial on [0, 1], |error| <= 1e-5.
    r = a * (0.99997726 + s * (-0.33262347 + s * (0.19354346 + s * (-0.11643287
                                                                    + s * (0.05265332 + s * -0.01172120)))))
    r = np.where(ay > ax, 0.5 * math.pi - r, r)
    r = np.where(x < 0, math.pi - r, r)
    return np.copysign(r, y)


class GridRayCaster:
    """Precomputed ray caster for one occupancy grid.

    Args:
        grid: a ``mrslam.mapio.Grid`` (its origin yaw must be 0).
        occupied_min: occupancy [%] from which a cell blocks beams and robots.

    Attributes:
        occupied: bool (height, width), True where a cell is an obstacle.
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
        # Boundary obstacle cells (an obstacle cell with a free 4-neighbour):
        # a beam coming from free space can only enter obstacles through one.
        occ = self.occupied
        free = np.zeros((self.height + 2, self.width + 2), dtype=bool)
        free[1:-1, 1:-1] = ~occ
        nb = free[:-2, 1:-1] | free[2:, 1:-1] | free[1:-1, :-2] | free[1:-1, 2:]
        rows, cols = np.nonzero(occ & nb)
        # Sort them by square tile (row-major) so cast() can pick nearby tiles.
        T = self._tile = 1.0  # [m]
        self._ntx = max(int(math.ceil(self.width * self.res / T)), 1)
        self._nty = max(int(math.ceil(self.height * self.res / T)), 1)
        tid = (np.minimum((rows * self.res // T).astype(np.int64), self._nty - 1) * self._ntx
               + np.minimum((cols * self.res // T).astype(np.int64), self._ntx - 1))
        order = np.argsort(tid, kind="stable")
        rows, cols, tid = rows[order], cols[order], tid[order]
        self._tile_start = np.searchsorted(tid, np.arange(self._ntx * self._nty + 1))
        self._all = np.arange(rows.size, dtype=np.int64)
        self._x0 = self.ox + cols * self.res
        self._y0 = self.oy + rows * self.res
        self._x1 = self._x0 + self.res
        self._y1 = self._y0 + self.res
        self._cx = self._x0 + 0.5 * self.res
        self._cy = self._y0 + 0.5 * self.res
        self._rh = self.res * math.sqrt(0.5)  # half-diagonal of a cell [m]
        # Which sides have a free neighbour: a beam can only enter the cell
        # through such a side, from the side's free half-plane.
        pr, pc = rows + 1, cols + 1
        self._free_w = free[pr, pc - 1]
        self._free_e = free[pr, pc + 1]
        self._free_s = free[pr - 1, pc]
        self._free_n = free[pr + 1, pc]

    # ------------------------------------------------------------------ helpers
    def _to_padded_cells(self, x, y):
        P = self._PAD
        return (np.asarray(x, float) - self.ox) / self.res + P, (np.asarray(y, float) - self.oy) / self.res + P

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
        # Candidate boundary cells: in tiles near the origin, within reach,
        # and with a free side facing the origin.
        reach = range_max + self._rh
        cand = self._tiles_near(x, y, reach)
        ex = self._cx[cand] - x
        ey = self._cy[cand] - y
        d2 = ex * ex + ey * ey
        keep = d2 < reach * reach
        keep &= ((self._free_w[cand] & (x < self._x0[cand])) | (self._free_e[cand] & (x > self._x1[cand]))
                 | (self._free_s[cand] & (y < self._y0[cand])) | (self._free_n[cand] & (y > self._y1[cand])))
        cand, ex, ey, d2 = cand[keep], ex[keep], ey[keep], d2[keep]
        if cand.size == 0:
            return out
        dist = np.sqrt(d2)
        z = self._rh / dist  # < 1: the origin is outside every candidate cell
        mid = 0.5 * (n - 1)
        amid = angle_min + inc * mid
        half = inc * mid
        zmax = float(z.max())
        wmax = math.asin(min(zmax, 1.0)) + 1e-4
        if half + wmax < math.pi:  # drop cells outside the field of view
            cb, sb = math.cos(amid), math.sin(amid)
            keep = (ex * cb + ey * sb) >= dist * math.cos(half + wmax)
            cand, ex, ey, dist, z = cand[keep], ex[keep], ey[keep], dist[keep], z[keep]
            if cand.size == 0:
                return out
        cb, sb = math.cos(-amid), math.sin(-amid)
        rel = _atan2(ex * sb + ey * cb, ex * cb - ey * sb)  # bearing from the scan's bisector
        f = rel / inc + mid
        # Angular half-width of the cell's circumscribed circle, in beams (with
        # margins for the approximations: asin(z) <= 1.01 z for z <= 0.2, and
        # the bearing's error <= 1e-5 rad).
        w = (z * 1.01 if zmax <= 0.2 else np.arcsin(z)) / inc + 2e-5 / inc
        if half + float(w.max()) * inc >= math.pi:
            # Wide scans: a cell near the wrap-around also covers beams 2*pi away.
            per = 2.0 * math.pi / inc
            lo_side, hi_side = f - w < 0, f + w > n - 1
            cand = np.concatenate([cand, cand[lo_side], cand[hi_side]])
            f = np.concatenate([f, f[lo_side] + per, f[hi_side] - per])
            w = np.concatenate([w, w[lo_side], w[hi_side]])
        lo = np.maximum(np.ceil(f - w), 0).astype(np.int64)
        hi = np.minimum(np.floor(f + w), n - 1).astype(np.int64)
        cnt = np.maximum(hi - lo + 1, 0)
        total = int(cnt.sum())
        if total == 0:
            return out
        # Expand to (cell, beam) pairs.
        which = np.repeat(np.arange(cnt.size), cnt)
        start = np.cumsum(cnt) - cnt
        beam = np.arange(total) - start[which] + lo[which]
        cell = cand[which]
        a = angle_min + inc * np.arange(n)
        dx, dy = np.cos(a), np.sin(a)
        dx[np.abs(dx) < 1e-12] = 1e-12
        dy[np.abs(dy) < 1e-12] = 1e-12
        ix, iy = (1.0 / dx)[beam], (1.0 / dy)[beam]
        # Slab test of each pair's ray against the cell square.
        t1 = (self._x0[cell] - x) * ix
        t2 = t1 + self.res * ix
        t3 = (self._y0[cell] - y) * iy
        t4 = t3 + self.res * iy
        t_in = np.maximum(np.minimum(t1, t2), np.minimum(t3, t4))
        t_out = np.minimum(np.maximum(t1, t2), np.maximum(t3, t4))
        ok = (t_in <= t_out) & (t_out > 0.0)
        np.minimum.at(out, beam[ok], np.maximum(t_in[ok], 0.0))
        out[out > range_max] = np.inf
        return out

    def _tiles_near(self, x, y, reach):
        """Indices of boundary cells in the tiles that a disc (x, y, reach) touches."""
        T = self._tile
        tx0 = max(int(math.floor((x - reach - self.ox) / T)), 0)
        tx1 = min(int(math.floor((x + reach - self.ox) / T)), self._ntx - 1)
        ty0 = max(int(math.floor((y - reach - self.oy) / T)), 0)
        ty1 = min(int(math.floor((y + reach - self.oy) / T)), self._nty - 1)
        if tx0 > tx1 or ty0 > ty1:
            return np.zeros(0, dtype=np.int64)
        if tx0 == 0 and ty0 == 0 and tx1 == self._ntx - 1 and ty1 == self._nty - 1:
            return self._all
        parts = []
        for ty in range(ty0, ty1 + 1):
            a = self._tile_start[ty * self._ntx + tx0]
            b = self._tile_start[ty * self._ntx + tx1 + 1]
            if b > a:
                parts.append(self._all[a:b])
        return np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)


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
