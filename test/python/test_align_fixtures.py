"""Synthetic buildings and map pairs with known relative pose (used by the
alignment/merging tests and by bench/align_merge), plus tests of the
generators themselves.

A building is a world-frame Grid drawn with cv2: corridors, rooms with doors
along them, furniture and pillars. A *view* of it is what one robot would
have mapped: the cells of a world window, resampled into the robot's own map
frame (its pose in the world is the unknown the aligner must find), at the
robot's resolution, with its own grid origin (offset and yaw).
"""

import math

import cv2
import numpy as np

from mrslam.mapio import Grid

UNK, FREE, OCC = -1, 0, 100


def make_building(seed, width_m=40.0, height_m=30.0, res=0.025, wall_m=0.15):
    """A random office-like building as a world-frame Grid (origin (0, 0, 0))."""
    rng = np.random.default_rng(seed)
    w, h = int(width_m / res), int(height_m / res)
    free = np.zeros((h, w), np.uint8)
    furniture = np.zeros((h, w), np.uint8)
    px = lambda m: int(round(m / res))  # noqa: E731
    wall = max(2, px(wall_m))

    def room_ok(x0, y0, x1, y1):
        if x0 < wall or y0 < wall or x1 >= w - wall or y1 >= h - wall:
            return False
        return free[y0 - wall:y1 + wall, x0 - wall:x1 + wall].sum() == 0

    corridors = []
    for _ in range(rng.integers(2, 4)):  # horizontal
        cw = px(rng.uniform(1.4, 2.6))
        y = px(rng.uniform(3, height_m - 3))
        x0, x1 = px(rng.uniform(1, 8)), px(rng.uniform(width_m - 8, width_m - 1))
        if free[y - 2 * wall:y + cw + 2 * wall, x0:x1].sum() == 0:
            free[y:y + cw, x0:x1] = 1
            corridors.append(("h", x0, y, x1, y + cw))
    for _ in range(rng.integers(2, 4)):  # vertical, crossing
        cw = px(rng.uniform(1.4, 2.6))
        x = px(rng.uniform(3, width_m - 3))
        y0, y1 = px(rng.uniform(1, 8)), px(rng.uniform(height_m - 8, height_m - 1))
        free[y0:y1, x:x + cw] = 1
        corridors.append(("v", x, y0, x + cw, y1))
    # rooms along both sides of every corridor, each with a door
    for kind, cx0, cy0, cx1, cy1 in corridors:
        along0, along1 = (cx0, cx1) if kind == "h" else (cy0, cy1)
        pos = along0
        while pos < along1:
            length = px(rng.uniform(2.5, 6.5))
            for side in (0, 1):
                depth = px(rng.uniform(2.5, 6.0))
                if rng.random() < 0.25:
                    continue
                a0, a1 = pos + wall, min(pos + length, along1) - wall
                if a1 - a0 < px(1.5):
                    continue
                if kind == "h":
                    ys = (cy1 + wall, cy1 + wall + depth) if side else (cy0 - wall - depth, cy0 - wall)
                    rect = (a0, ys[0], a1, ys[1])
                else:
                    xs = (cx1 + wall, cx1 + wall + depth) if side else (cx0 - wall - depth, cx0 - wall)
                    rect = (xs[0], a0, xs[1], a1)
                x0, y0, x1, y1 = rect
                if not room_ok(x0, y0, x1, y1):
                    continue
                free[y0:y1, x0:x1] = 1
                door = px(0.9)
                d0 = int(rng.integers(a0, max(a0 + 1, a1 - door)))
                if kind == "h":
                    yd = (cy1, cy1 + wall) if side else (cy0 - wall, cy0)
                    free[yd[0]:yd[1], d0:d0 + door] = 1
                else:
                    xd = (cx1, cx1 + wall) if side else (cx0 - wall, cx0)
                    free[d0:d0 + door, xd[0]:xd[1]] = 1
                # furniture: a few boxes inside the room, away from the door side
                for _ in range(rng.integers(0, 4)):
                    bw, bh = px(rng.uniform(0.4, 1.4)), px(rng.uniform(0.4, 1.4))
                    if x1 - x0 - bw <= 2 * wall or y1 - y0 - bh <= 2 * wall:
                        continue
                    bx = int(rng.integers(x0 + wall, x1 - bw - wall))
                    by = int(rng.integers(y0 + wall, y1 - bh - wall))
                    if rng.random() < 0.5:
                        cv2.rectangle(furniture, (bx, by), (bx + bw, by + bh), 1, -1)
                    else:
                        cv2.circle(furniture, (bx + bw // 2, by + bh // 2), max(2, min(bw, bh) // 2), 1, -1)
            pos += length
    # a few pillars in the corridors
    for kind, cx0, cy0, cx1, cy1 in corridors:
        for _ in range(rng.integers(0, 3)):
            cx = int(rng.integers(cx0, cx1))
            cy = int(rng.integers(cy0, cy1))
            cv2.circle(furniture, (cx, cy), px(0.15), 1, -1)
    k = np.ones((2 * wall + 1, 2 * wall + 1), np.uint8)
    walls = (cv2.dilate(free, k) > 0) & (free == 0)
    data = np.full((h, w), UNK, np.int8)
    data[free > 0] = FREE
    data[walls] = OCC
    inner = (free > 0) & (furniture > 0)
    # furniture: its outline is what a laser sees
    fo = inner & (cv2.erode(inner.astype(np.uint8), np.ones((3, 3), np.uint8)) == 0)
    data[fo] = OCC
    data[inner & ~fo] = UNK
    return Grid(data, res, (0.0, 0.0, 0.0))


def _pose_mat(x, y, th):
    c, s = math.cos(th), math.sin(th)
    return np.array([[c, -s, x], [s, c, y], [0, 0, 1.0]])


def view(world, window, pose_w, res, grid_yaw=0.0, margin_m=1.0, bend=0.0, region=None):
    """The part of ``world`` inside ``window`` as a robot with map frame at
    ``pose_w`` (x, y, theta in the world) would store it.

    Args:
        window: (x0, y0, x1, y1) world rectangle [m] (cells outside: unknown),
            or None with ``region`` a boolean mask on the world grid.
        res: the view's resolution [m/cell]; grid_yaw: its origin's yaw.
        bend: SLAM-like drift [rad/m]: a world point at distance u along the
            window's x axis from its centre is rotated by bend * u about it.
    Returns:
        Grid in the view's map frame.
    """
    if window is not None:
        x0, y0, x1, y1 = window
    else:
        rr, cc = np.nonzero(region)
        x0, x1 = cc.min() * world.resolution, (cc.max() + 1) * world.resolution
        y0, y1 = rr.min() * world.resolution, (rr.max() + 1) * world.resolution
    t_wv = _pose_mat(*pose_w)
    t_vw = np.linalg.inv(t_wv)
    corners = np.array([[x0, y0, 1], [x1, y0, 1], [x1, y1, 1], [x0, y1, 1]], float).T
    cv_ = t_vw @ corners  # corners in the view frame
    # grid frame: rotated by grid_yaw in the view frame
    rg = _pose_mat(0, 0, grid_yaw)
    cg = np.linalg.inv(rg) @ cv_
    gx0, gy0 = cg[0].min() - margin_m, cg[1].min() - margin_m
    gw = int(math.ceil((cg[0].max() + margin_m - gx0) / res))
    gh = int(math.ceil((cg[1].max() + margin_m - gy0) / res))
    ox, oy = (rg @ np.array([gx0, gy0, 1.0]))[:2]
    origin = (float(ox), float(oy), float(grid_yaw))
    # world coordinates of cell centres (separable: one row and one column vector)
    m = t_wv @ rg
    gxs = gx0 + (np.arange(gw) + 0.5) * res
    gys = gy0 + (np.arange(gh) + 0.5) * res
    wx = (m[0, 0] * gxs[None, :] + (m[0, 1] * gys + m[0, 2])[:, None]).ravel()
    wy = (m[1, 0] * gxs[None, :] + (m[1, 1] * gys + m[1, 2])[:, None]).ravel()
    if bend:
        cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        u = wx - cx
        a = bend * u
        dx, dy = wx - cx, wy - cy
        wx, wy = cx + np.cos(a) * dx - np.sin(a) * dy, cy + np.sin(a) * dx + np.cos(a) * dy
    fx = (wx / world.resolution - 0.5).reshape(gh, gw).astype(np.float32)
    fy = (wy / world.resolution - 0.5).reshape(gh, gw).astype(np.float32)
    src = (world.data.astype(np.int16) + 1).astype(np.uint8)
    if region is not None:
        src = np.where(region, src, 0).astype(np.uint8)
    out = cv2.remap(src, fx, fy, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    data = out.astype(np.int16) - 1
    if window is not None:
        inside = (wx >= x0) & (wx < x1) & (wy >= y0) & (wy < y1)
        data[~inside.reshape(gh, gw)] = UNK
    return Grid(data.astype(np.int8), res, origin)


def relative_pose(pose_wa, pose_wb):
    """Pose of B's map frame in A's map frame, given both in the world."""
    m = np.linalg.inv(_pose_mat(*pose_wa)) @ _pose_mat(*pose_wb)
    return float(m[0, 2]), float(m[1, 2]), math.atan2(m[1, 0], m[0, 0])


def known_overlap(world, win_a, win_b):
    """Fraction of the smaller window's known cells that are also in the other."""
    r = world.resolution
    known = world.data >= 0

    def mask(win):
        m = np.zeros_like(known)
        x0, y0, x1, y1 = [int(round(v / r)) for v in win]
        m[max(0, y0):max(0, y1), max(0, x0):max(0, x1)] = True
        return m & known

    ma, mb = mask(win_a), mask(win_b)
    n = min(ma.sum(), mb.sum())
    return float((ma & mb).sum() / n) if n else 0.0


def make_pair(world, rng, overlap, size_m=(14.0, 12.0), res_a=0.05, res_b=0.05,
              bend=0.0, random_grid_yaw=True):
    """Two views of ``world`` whose windows overlap by about ``overlap`` (0..1).

    Returns (grid_a, grid_b, true pose of B in A, measured known overlap).
    """
    W, H = world.width * world.resolution, world.height * world.resolution
    sw, sh = size_m
    for _ in range(200):
        x0 = rng.uniform(0, W - sw)
        y0 = rng.uniform(0, H - sh)
        win_a = (x0, y0, x0 + sw, y0 + sh)
        # shift B along a random direction so that the rectangle overlap ~ overlap
        ang = rng.uniform(0, 2 * math.pi)
        ca, sa = abs(math.cos(ang)), abs(math.sin(ang))
        lo, hi = 0.0, max(sw, sh) * 2
        for _ in range(30):  # bisection on the shift distance
            d = 0.5 * (lo + hi)
            ov = max(0, sw - d * ca) * max(0, sh - d * sa) / (sw * sh)
            lo, hi = (d, hi) if ov > overlap else (lo, d)
        dx, dy = d * math.cos(ang), d * math.sin(ang)
        win_b = (x0 + dx, y0 + dy, x0 + dx + sw, y0 + dy + sh)
        if win_b[0] < 0 or win_b[1] < 0 or win_b[2] > W or win_b[3] > H:
            continue
        ov = known_overlap(world, win_a, win_b)
        ka = (world.data[int(y0 / world.resolution):int((y0 + sh) / world.resolution),
                         int(x0 / world.resolution):int((x0 + sw) / world.resolution)] >= 0).mean()
        if ka < 0.3:
            continue
        break
    pose_a = (rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-math.pi, math.pi))
    pose_b = (rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-math.pi, math.pi))
    ya = rng.uniform(-0.5, 0.5) if random_grid_yaw else 0.0
    yb = rng.uniform(-0.5, 0.5) if random_grid_yaw else 0.0
    ga = view(world, win_a, pose_a, res_a, grid_yaw=ya)
    gb = view(world, win_b, pose_b, res_b, grid_yaw=yb, bend=bend)
    return ga, gb, relative_pose(pose_a, pose_b), ov


def make_disjoint_pair(world, rng, size_m=(14.0, 12.0), res=0.05, gap_m=1.0):
    """Two views of disjoint windows of the same building (no true overlap)."""
    W, H = world.width * world.resolution, world.height * world.resolution
    sw, sh = size_m
    for _ in range(500):
        x0, y0 = rng.uniform(0, W - sw), rng.uniform(0, H - sh)
        x1, y1 = rng.uniform(0, W - sw), rng.uniform(0, H - sh)
        if x1 >= x0 + sw + gap_m or x0 >= x1 + sw + gap_m or y1 >= y0 + sh + gap_m or y0 >= y1 + sh + gap_m:
            break
    else:
        raise RuntimeError("building too small for disjoint windows")
    pa = (0.0, 0.0, rng.uniform(-math.pi, math.pi))
    pb = (0.0, 0.0, rng.uniform(-math.pi, math.pi))
    return (view(world, (x0, y0, x0 + sw, y0 + sh), pa, res),
            view(world, (x1, y1, x1 + sw, y1 + sh), pb, res))


def pose_error(est, true):
    """(translation error [m], |rotation error| [rad])."""
    return math.hypot(est[0] - true[0], est[1] - true[1]), abs(
        math.atan2(math.sin(est[2] - true[2]), math.cos(est[2] - true[2])))


def overlap_error(grid_b, est, true, grid_a=None):
    """Mean displacement [m] of B's known cells placed by est instead of true."""
    d = grid_b.data
    rows, cols = np.nonzero(d >= 0)
    if len(rows) > 20000:
        sel = np.linspace(0, len(rows) - 1, 20000).astype(int)
        rows, cols = rows[sel], cols[sel]
    x, y = grid_b.cell_to_world(cols + 0.5, rows + 0.5)
    p = np.stack([x, y, np.ones_like(x)])
    q1 = _pose_mat(*est) @ p
    q2 = _pose_mat(*true) @ p
    return float(np.mean(np.hypot(q1[0] - q2[0], q1[1] - q2[1])))


# --------------------------------------------------------------------------- tests of the fixtures

def test_building_has_rooms_and_walls():
    b = make_building(1)
    free = (b.data == FREE).mean()
    occ = (b.data == OCC).mean()
    assert 0.15 < free < 0.8 and 0.01 < occ < 0.2


def test_view_identity_reproduces_world():
    b = make_building(2)
    g = view(b, (5, 5, 15, 12), (0.0, 0.0, 0.0), b.resolution, grid_yaw=0.0, margin_m=0.0)
    assert abs(g.origin[0] - 5) < 1e-9 and abs(g.origin[1] - 5) < 1e-9
    c0, r0 = int(round(5 / b.resolution)), int(round(5 / b.resolution))
    ref = b.data[r0:r0 + g.height, c0:c0 + g.width]
    assert (ref == g.data).mean() > 0.99


def test_view_places_world_points_by_pose():
    b = make_building(3)
    pose = (2.0, -1.0, 0.7)
    g = view(b, (5, 5, 20, 15), pose, 0.05, grid_yaw=0.3)
    rows, cols = np.nonzero(g.data == OCC)
    xv, yv = g.cell_to_world(cols + 0.5, rows + 0.5)
    m = _pose_mat(*pose) @ np.stack([xv, yv, np.ones_like(xv)])
    wc = np.clip((m[0] / b.resolution).astype(int), 0, b.width - 1)
    wr = np.clip((m[1] / b.resolution).astype(int), 0, b.height - 1)
    assert (b.data[wr, wc] == OCC).mean() > 0.9


def add_noise(grid, rng, dropout=0.0, salt=0.0, blobs=0):
    """A noisy copy: ``dropout`` fraction of wall cells lost in 0.5 m patches
    (unknown), ``salt`` fraction of free cells flipped to occupied, and
    ``blobs`` spurious obstacles (people, chairs) in free space."""
    g = grid.copy()
    d = g.data
    h, w = d.shape
    r = max(1, int(round(0.25 / g.resolution)))
    if dropout > 0:
        occ = np.argwhere(d == OCC)
        target = int(dropout * len(occ))
        m = np.zeros((h, w), np.uint8)
        removed = 0
        while len(occ) and removed < target:  # 0.5 m patches until the fraction is reached
            for rr, cc in occ[rng.integers(0, len(occ), 5)]:
                cv2.circle(m, (int(cc), int(rr)), r, 1, -1)
            removed = int(np.count_nonzero((m > 0) & (d == OCC)))
        d[(m > 0) & (d == OCC)] = UNK
    if salt > 0:
        fr = np.argwhere(d == FREE)
        n = int(salt * len(fr))
        if n:
            sel = fr[rng.integers(0, len(fr), n)]
            d[sel[:, 0], sel[:, 1]] = OCC
    fr = np.argwhere(d == FREE)
    for _ in range(blobs):
        if not len(fr):
            break
        rr, cc = fr[rng.integers(0, len(fr))]
        m = np.zeros((h, w), np.uint8)
        cv2.circle(m, (int(cc), int(rr)), max(1, int(0.2 / g.resolution)), 1, -1)
        d[(m > 0) & (d == FREE)] = OCC
    return g
