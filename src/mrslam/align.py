"""Alignment of two occupancy grids with unknown relative pose (ROS-free).

``align(grid_a, grid_b, params)`` returns the pose (x, y, theta) of B's map
frame in A's map frame, with its evidence. The method is mapstitch's, made
robust:

1. both grids are resampled to one working resolution (the coarser one, at
   least ``min_working_resolution``), keeping free / occupied / unknown as
   three explicit classes; speckle (tiny occupied blobs) becomes unknown;
2. features (ORB or SIFT) are detected on an image of the grid (walls white,
   free black, unknown grey) only near walls, so that the free/unknown
   frontier (which differs between robots) makes no features;
3. brute-force matching with cross-check;
4. a rigid fit without scale: RANSAC on 2-point minimal sets (vectorised,
   ORB keypoint orientations must agree with the sample's rotation), several
   distinct hypotheses, each refined by least squares (Kabsch) on its
   inliers; further hypotheses come from a correlative search (rotations
   from the circular correlation of wall-orientation histograms, translation
   from an FFT correlation of walls-on-walls minus walls-on-free-space);
   every hypothesis is refined by ICP of B's occupied cells on A's
   (nearest neighbours from a distance transform), for sub-cell accuracy,
   and the best two by a pattern search on their score (the polish);
5. hypotheses are ranked by their evidence on the overlap (matched wall
   cells, discounted by the disagreement; a wall one map has and the other
   did not see, next to the other's unknown cells, counts neither way), those
   whose overlap is too small
   to be accepted (walls laid on walls back to back: a perfect score from a
   sliver) after all the others, and the best one is validated:
   proper rotation (orthonormal, det 1, finite), enough feature inliers
   (counted at their own least-squares fit when that is the same placement),
   Birk & Carpin's acceptance index (agreement / (agreement + disagreement)
   over cells known in both maps) above a threshold, enough of the walls
   matched, little wall in the other map's free space (next to its unknown
   cells, where it lost a wall, counts neither way), a minimum overlap, no
   distinct runner-up explaining the maps nearly as well (ambiguity; one held by
   the same feature inliers is the same hypothesis, not another) and no
   degeneracy (the evidence must not survive shifting the result along the
   main wall directions or turning it: a corridor slid along itself). The
   amounts of evidence needed (matched walls, overlap) are absolute for large
   maps and relative to the smaller map for small ones (a 4 m room); few
   feature inliers may be replaced by overwhelming, sharp, unambiguous dense
   evidence that no other placement (sliver or not) outscores, and many
   feature inliers on a sharp placement waive the tests
   of wall agreement (cluttered maps);
6. if the best hypothesis is rejected, a second chance: more RANSAC
   hypotheses and a correlative search with a lighter free-space penalty and
   more peaks (and the same search on a finer cell) go through steps 4-5
   together with the first ones (an accepted
   first-pass result never changes); a placement then rejected for its matched
   walls alone is accepted on half of them if it is sharp, unambiguous and
   twice as good as the best placement of B's mirror image in A (the decoy:
   how well a map like B fits A by coincidence);
7. an accepted placement is refined below the cell (``fine``): the validation's
   score counts walls within a tolerance and is flat near the best fit, so the
   walls of each map near the other's are fitted to the other's walls on
   bilinear distance fields with a robust (Cauchy) loss; the result moves B's
   walls by at most the wall tolerance, and the reported evidence is the
   validated placement's.

A pair that does not overlap comes back with ``ok=False`` and a reason.
``check_placement`` judges a placement found elsewhere (a teammate's alignment of this
robot's map, inverted) by the tests of step 5 that judge the placement itself.
``TransformHistory`` keeps one teammate's accepted transforms consistent
over time.
"""

import math
import time
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from mrslam.mapio import Grid

UNKNOWN_C, FREE_C, OCC_C = 0, 1, 2


@dataclass
class AlignParams:
    """Parameters of :func:`align` (lengths in working cells unless noted)."""

    detector: str = "orb"               # "orb" or "sift"
    n_features: int = 3000              # features per map
    feature_wall_dilation: int = 0      # [cells] walls thickened for the feature image only
    working_resolution: float = 0.0     # [m/cell]; 0: the coarser of the two, >= the minimum below
    min_working_resolution: float = 0.05  # [m/cell] finer maps are coarsened to this for features
    occupied_threshold: int = 65        # cell value >= this is occupied (map_saver's 0.65)
    free_threshold: int = 20            # 0 <= cell value <= this is free (map_saver's 0.196)
    min_wall_area_m2: float = 0.02      # occupied blobs smaller than this are speckle (-> unknown)
    ransac_iterations: int = 4000       # 2-point samples
    ransac_tolerance: float = 3.0       # inlier distance [working cells]
    orientation_tolerance_deg: float = 25.0  # ORB keypoint orientations vs. a sample's rotation
    n_hypotheses: int = 8               # distinct RANSAC hypotheses refined and scored
    min_inliers: int = 5                # feature correspondences consistent with the accepted fit
    inlier_refit: bool = True           # ...or, if more, those of the matches within 2x ransac_tolerance that
                                        # their own least-squares fit fits, if that fit is the same placement
                                        # (moves them <= ransac_tolerance on average, turns <= degeneracy_turn_deg)
    rich_inliers: int = 15              # this many (with 2x the needed walls, sharp, unambiguous) waive
                                        # the wall-match, discounted-evidence and conflict tests
    rich_max_degeneracy: float = 0.1    # (sharp: degeneracy <= this)
    supported_score_factor: float = 0.5  # >= min_inliers on a sharp (rich_max_degeneracy), unambiguous
                                        # (dense_only_ambiguity) placement: min_score_m x this suffices
    refine: bool = True                 # ICP refinement on occupied cells
    correlative: bool = True            # also hypotheses from a correlative search (below)
    rotation_peaks: int = 4             # orientation-histogram peaks tried (each with its 180-deg twin)
    rotation_fan: int = 0               # also rotations +-1..rotation_fan x rotation_fan_deg around each peak
    rotation_fan_deg: float = 1.0
    correlation_cells: int = 3          # coarse correlation cell [working cells]...
    correlation_max_cells: int = 200    # ...or larger, so that a map spans at most this many
    correlation_free_weight: float = 3.0  # penalty of walls on the other map's free space
    translation_peaks: int = 2          # correlation peaks kept per rotation
    n_correlative: int = 8              # correlative hypotheses refined and scored
    n_full_score: int = 4               # best pre-ranked hypotheses scored at full resolution
    icp_iterations: int = 25
    polish: bool = True                 # pattern search of the best two placements on their full score
    polish_max_evals: int = 60
    fine: bool = True                   # an accepted placement is refined below the cell: least squares
    fine_max_evals: int = 120           # of the walls near the other map's walls (_fine), pattern search
    fine_step: float = 1.0              # [working cells] first step of that search (smaller steps
                                        # could stop in a local minimum short of the plateau's best)
    fine_select: float = 1.5            # [working cells] walls this near the other map's walls take part
    fine_cap: float = 3.0               # [working cells] distances capped here
    fine_robust: float = 0.5            # [working cells] Cauchy scale of the loss (walls seen from one side
                                        # only, a cell off the other's, do not pull); 0: squared distances
    fine_min_score: float = 0.5         # the refined placement keeps this fraction of the validated score
    wall_tolerance: float = 1.5         # a wall cell "agrees" within this [working cells]
    wall_edge_unknown: bool = True      # a wall cell without the other map's wall within the tolerance
                                        # counts against the wall match only if no unknown cell of the
                                        # other map is within the tolerance either (a wall the other
                                        # robot did not see, next to the free cells it did see)
    conflict_edge_unknown: bool = True  # (with wall_edge_unknown) a wall in the other map's free space
                                        # next to that map's unknown cells is no conflict either
    min_acceptance: float = 0.9         # Birk & Carpin acceptance index on the overlap
    min_wall_match: float = 0.65        # fraction of overlapping wall cells near the other map's walls
    max_conflict_ratio: float = 1.0     # walls in the other map's free space / matched wall cells
    min_overlap_m2: float = 10.0        # [m^2] cells known in both maps, or min_overlap_frac of the
    min_overlap_frac: float = 0.5       # smaller map's known area if that is less (small maps)
    min_matched_wall_m: float = 25.0    # [m] matched wall cells x working resolution (both maps, averaged),
    min_matched_wall_frac: float = 0.5  # or this fraction of the smaller map's walls if that is less,
    min_matched_wall_floor_m: float = 8.0  # but never less than this [m]
    min_score_m: float = 3.0            # [m] the same, discounted by wall_match^8 x acceptance^16
    ambiguity_ratio: float = 0.6        # reject if a distinct runner-up scores >= this x the best
    ambiguity_min_wall_frac: float = 0.5  # (a runner-up matching less wall than this x the needed is none)
    supported_ignores_slivers: bool = True  # (nor, for a best with >= min_inliers, a sliver of overlap
                                        # with fewer of its own)
    same_inliers_frac: float = 0.5      # (nor is one that shares this fraction of the best's feature
                                        # inliers, and at least min_inliers: the same hypothesis; 0: off)
    degeneracy_shift_m: float = 0.5     # [m] shifts of the result along the main wall directions...
    degeneracy_turn_deg: float = 2.0    # ...and turns of it (at least this, and at least enough to move
    degeneracy_turn_cells: float = 3.0  # B's walls by this many cells on average), compared with the result's score
    max_degeneracy: float = 0.5         # reject if a perturbed result keeps this fraction of the score
    dense_only_wall_factor: float = 3.0     # with < min_inliers, accept only if matched walls >= this x
    dense_only_wall_frac: float = 0.6       # min_matched_wall_m, or >= this fraction of the smaller map's
    dense_only_score_factor: float = 2.0    # walls, or discounted evidence >= this x min_score_m (with
    dense_only_score_degeneracy: float = 0.2  # enough walls and degeneracy <= this, with at least
    dense_only_score_inliers: int = 0       # this many feature inliers);
    dense_only_max_degeneracy: float = 0.2  # and degeneracy <= this and
    dense_only_ambiguity: float = 0.3       # runner-up score ratio <= this (non-degenerate runner-ups only)
    # second chance, only when the best hypothesis of the above is rejected: more
    # hypotheses through the same ranking and validation (an accepted result of
    # the first pass is never changed by them)
    fallback: bool = True
    fallback_free_weight: float = 0.3   # correlation_free_weight of the second correlative search
    fallback_rotation_peaks: int = 8    # rotation_peaks of it
    fallback_rotation_fan: int = 0      # rotation_fan of it (rotation_fan_deg steps)
    fallback_translation_peaks: int = 24  # translation_peaks of it
    fallback_n_correlative: int = 128   # correlative hypotheses of it refined and scored
    fallback_correlation_max_cells: int = 400  # and the same search again (ranked apart, fallback_n_correlative
    fallback_correlation_cells: int = 2  # more) on a finer cell, the coarser of span / the first of these and
                                        # the second in working cells (fallback_correlation_max_cells 0: not)
    fallback_n_hypotheses: int = 16     # distinct RANSAC hypotheses (the first n_hypotheses are the first pass')
    # mirror decoy, only when the result is rejected for too few matched walls (or the
    # dense-only path's walls) alone: B's mirror image (same walls, corridors and rooms,
    # no true placement in A) is aligned the same way; the placement is accepted on
    # decoy_wall_factor x the needed walls if its score beats the decoy's best by
    # decoy_ratio, and it is sharp (rich_max_degeneracy) and unambiguous (dense_only_ambiguity)
    decoy_ratio: float = 2.0            # 0: off
    decoy_wall_factor: float = 0.5
    seed: int = 0                       # RANSAC random seed (results are deterministic)


def set_param(params, assignment):
    """Override one field of ``params`` (an AlignParams) from ``"NAME=VALUE"`` (the benches'
    ``--set``), VALUE converted to the field's type (bool: 1/true/yes). Raises ValueError with
    a message for an unknown field or a value of the wrong type."""
    name, _, val = assignment.partition("=")
    if not hasattr(params, name):
        raise ValueError("AlignParams has no field %r" % name)
    typ = type(getattr(params, name))
    try:
        setattr(params, name, (val.lower() in ("1", "true", "yes")) if typ is bool else typ(val))
    except ValueError:
        raise ValueError("%s needs a %s, not %r" % (name, typ.__name__, val)) from None


@dataclass
class AlignResult:
    """Pose of B's map frame in A's map frame and its evidence."""

    ok: bool
    x: float = 0.0          # [m]
    y: float = 0.0          # [m]
    theta: float = 0.0      # [rad], in (-pi, pi]
    inliers: int = 0        # feature correspondences consistent with the transform
    acceptance: float = 0.0  # Birk & Carpin acceptance index on cells known in both maps
    ms: float = 0.0         # wall time of the alignment [ms]
    reason: str = ""        # why not ok (empty if ok)
    wall_match: float = 0.0  # fraction of B's overlapping wall cells within tolerance of A's walls
    overlap_m2: float = 0.0  # area known in both maps [m^2]
    matches: int = 0        # cross-checked feature matches
    extra: dict = field(default_factory=dict)
    placement: tuple = field(default=None, repr=False, compare=False)  # (r, t) in grid metres, internal

    def to_json_dict(self):
        """The CLI's JSON object (keys ok, x, y, theta, inliers, acceptance, ms)."""
        return {"ok": bool(self.ok), "x": float(self.x), "y": float(self.y),
                "theta": float(self.theta), "inliers": int(self.inliers),
                "acceptance": float(self.acceptance), "ms": round(float(self.ms), 2)}


# --------------------------------------------------------------------------- geometry

def wrap_angle(a):
    """Angle wrapped into (-pi, pi]."""
    a = math.fmod(float(a) + math.pi, 2.0 * math.pi)
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi


def pose_to_matrix(x, y, theta):
    """3x3 homogeneous matrix of a 2-D pose."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])


def matrix_to_pose(m):
    """(x, y, theta) of a 3x3 homogeneous rigid transform."""
    return float(m[0, 2]), float(m[1, 2]), math.atan2(m[1, 0], m[0, 0])


def is_proper_rotation(r, tol=1e-6):
    """True if r is a finite 2x2 orthonormal matrix with determinant +1."""
    r = np.asarray(r, float)
    if r.shape != (2, 2) or not np.all(np.isfinite(r)):
        return False
    return bool(np.allclose(r.T @ r, np.eye(2), atol=tol) and abs(np.linalg.det(r) - 1.0) < tol)


def kabsch_2d(src, dst, weights=None):
    """Least-squares rotation R and translation t with dst ~ R src + t (no scale)."""
    src = np.asarray(src, float)
    dst = np.asarray(dst, float)
    w = np.ones(len(src)) if weights is None else np.asarray(weights, float)
    ws = w.sum()
    cs = (w[:, None] * src).sum(0) / ws
    cd = (w[:, None] * dst).sum(0) / ws
    a, b = src - cs, dst - cd
    h = (w[:, None] * a).T @ b
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    r = vt.T @ np.diag([1.0, d]) @ u.T
    return r, cd - r @ cs


# --------------------------------------------------------------------------- working grids

class _Work:
    """A grid resampled to the working resolution, as classes + wall points."""

    def __init__(self, grid, res, params):
        d = grid.data
        occ = (d >= params.occupied_threshold).astype(np.float32)
        free = ((d >= 0) & (d <= params.free_threshold)).astype(np.float32)
        h, w = d.shape
        ratio = res / grid.resolution
        if abs(ratio - 1.0) > 1e-6:
            nw, nh = max(1, int(round(w / ratio))), max(1, int(round(h / ratio)))
            occ = cv2.resize(occ, (nw, nh), interpolation=cv2.INTER_AREA)
            free = cv2.resize(free, (nw, nh), interpolation=cv2.INTER_AREA)
            self.sx, self.sy = w * grid.resolution / nw, h * grid.resolution / nh
            occ_m = occ >= 0.25
            free_m = (free >= 0.5) & ~occ_m
        else:
            self.sx = self.sy = grid.resolution
            occ_m = occ > 0.5
            free_m = free > 0.5
        if params.min_wall_area_m2 > 0:
            # speckle (isolated occupied cells: sensor noise, moving people) -> unknown
            n, lab, stats, _ = cv2.connectedComponentsWithStats(occ_m.astype(np.uint8), connectivity=8)
            small = stats[:, cv2.CC_STAT_AREA] * (self.sx * self.sy) < params.min_wall_area_m2
            small[0] = False
            if small.any():
                speck = small[lab]
                occ_m = occ_m & ~speck
                free_m = free_m & ~speck
        self.cls = np.zeros(occ_m.shape, np.uint8)
        self.cls[free_m] = FREE_C
        self.cls[occ_m] = OCC_C
        self.occ = occ_m
        self.origin = grid.origin
        self.res = res
        rows, cols = np.nonzero(occ_m)
        self.occ_px = np.stack([cols, rows], 1).astype(np.float64)
        self.occ_pts = self.px_to_metric(self.occ_px)
        kr, kc = np.nonzero(np.any(self.cls != UNKNOWN_C, axis=1))[0], np.nonzero(np.any(self.cls != UNKNOWN_C, axis=0))[0]
        if len(kr):
            box = np.array([[kc[0], kr[0]], [kc[-1] + 1, kr[0]], [kc[-1] + 1, kr[-1] + 1], [kc[0], kr[-1] + 1]], float)
        else:
            box = np.zeros((4, 2))
        self.known_box = np.stack([box[:, 0] * self.sx, box[:, 1] * self.sy], 1)  # metric corners
        self._dist = None
        self._unk = None
        self._hist = None

    def coarsened(self, factor, params):
        """This working grid at ``factor`` times its cell size (walls kept)."""
        d = np.full(self.cls.shape, -1, np.int8)
        d[self.cls == FREE_C] = 0
        d[self.cls == OCC_C] = 100
        p2 = AlignParams(**{**params.__dict__, "min_wall_area_m2": 0.0})
        return _Work(Grid(d, self.sx, self.origin), self.res * factor, p2)

    def px_to_metric(self, px):
        return np.stack([(px[:, 0] + 0.5) * self.sx, (px[:, 1] + 0.5) * self.sy], 1)

    def metric_to_px(self, pts):
        return np.stack([pts[:, 0] / self.sx - 0.5, pts[:, 1] / self.sy - 0.5], 1)

    def nearest_unknown(self):
        """Distance [cells] to the nearest unknown cell, per pixel; beyond the grid's edge
        is unknown (as in a grid warped into another's frame)."""
        if self._unk is None:
            self._unk = _distance_to(np.pad(self.cls == UNKNOWN_C, 1, constant_values=True))[1:-1, 1:-1]
        return self._unk

    def nearest_wall(self):
        """Distance [cells] to the nearest wall and that wall's pixel, per pixel."""
        if self._dist is None:
            src = np.where(self.occ, 0, 255).astype(np.uint8)
            dist, labels = cv2.distanceTransformWithLabels(src, cv2.DIST_L2, 5,
                                                           labelType=cv2.DIST_LABEL_PIXEL)
            # labels number the zero pixels 1..n in row-major order
            zr, zc = np.nonzero(src == 0)
            lut = np.zeros((len(zr) + 1, 2), np.float64)
            lut[1:, 0], lut[1:, 1] = zc, zr
            self._dist = (dist, labels, lut)
        return self._dist


def _distance_to(mask):
    """Distance [cells] of every pixel to the nearest True pixel of ``mask``."""
    return cv2.distanceTransform(np.where(mask, 0, 255).astype(np.uint8), cv2.DIST_L2, 5)


def _feature_image(work, dilation=0):
    """Walls white, free black, unknown dark grey, slightly blurred; features
    only near walls (the free/unknown frontier differs between robots)."""
    occ = work.cls == OCC_C
    if dilation > 0:  # thin (1-cell, broken) walls: close them for the detector
        k = 2 * dilation + 1
        occ = cv2.dilate(occ.astype(np.uint8), np.ones((k, k), np.uint8)) > 0
    img = np.where(occ, 255, np.where(work.cls == FREE_C, 0, 100)).astype(np.uint8)
    img = cv2.GaussianBlur(img, (0, 0), 1.0)
    mask = cv2.dilate(work.occ.astype(np.uint8), np.ones((7, 7), np.uint8))
    return img, mask


def _detect(work, params):
    img, mask = _feature_image(work, params.feature_wall_dilation)
    if params.detector == "orb":
        det = cv2.ORB_create(nfeatures=params.n_features, scaleFactor=1.3, nlevels=4,
                             edgeThreshold=19, patchSize=31, fastThreshold=5)
        norm = cv2.NORM_HAMMING
    elif params.detector == "sift":
        det = cv2.SIFT_create(nfeatures=params.n_features)
        norm = cv2.NORM_L2
    else:
        raise ValueError("unknown detector %r (use 'orb' or 'sift')" % params.detector)
    kps, desc = det.detectAndCompute(img, mask)
    if desc is None or len(kps) == 0:
        return np.zeros((0, 2)), np.zeros(0), None, norm
    px = np.array([k.pt for k in kps], np.float64)
    ang = np.radians([k.angle for k in kps])
    return work.px_to_metric(px), ang, desc, norm


# --------------------------------------------------------------------------- robust fit

def _ransac(pa, pb, ang_d, tol, params, rng, n_hypotheses):
    """Vectorised 2-point RANSAC: up to ``n_hypotheses`` distinct fits (R, t, inlier
    mask) in the order they were found, by sample support; :func:`_ranked`
    ranks them. The first k of them are the fits of a run asked for k."""
    n = len(pa)
    if n < 2:
        return []
    k = params.ransac_iterations
    i = rng.integers(0, n, k)
    j = rng.integers(0, n, k)
    da, db = pa[j] - pa[i], pb[j] - pb[i]
    la, lb = np.hypot(da[:, 0], da[:, 1]), np.hypot(db[:, 0], db[:, 1])
    good = (i != j) & (la > 4 * tol) & (np.abs(la - lb) < 2 * tol)
    th = np.arctan2(da[:, 1], da[:, 0]) - np.arctan2(db[:, 1], db[:, 0])
    if ang_d is not None:
        # keypoint orientations must roughly agree with the pair's rotation
        ok_i = np.abs(np.angle(np.exp(1j * (ang_d[i] - th)))) < math.radians(params.orientation_tolerance_deg)
        ok_j = np.abs(np.angle(np.exp(1j * (ang_d[j] - th)))) < math.radians(params.orientation_tolerance_deg)
        good &= ok_i & ok_j
    if not np.any(good):
        return []
    i, j, th = i[good], j[good], th[good]
    c, s = np.cos(th), np.sin(th)
    # t = pa_i - R pb_i
    tx = pa[i, 0] - (c * pb[i, 0] - s * pb[i, 1])
    ty = pa[i, 1] - (s * pb[i, 0] + c * pb[i, 1])
    tol2 = tol * tol
    counts = np.empty(len(th), np.int64)
    chunk = max(1, 4000000 // max(n, 1))
    for s0 in range(0, len(th), chunk):
        sl = slice(s0, s0 + chunk)
        qx = c[sl, None] * pb[None, :, 0] - s[sl, None] * pb[None, :, 1] + tx[sl, None] - pa[None, :, 0]
        qy = s[sl, None] * pb[None, :, 0] + c[sl, None] * pb[None, :, 1] + ty[sl, None] - pa[None, :, 1]
        counts[sl] = np.count_nonzero(qx * qx + qy * qy < tol2, axis=1)
    order = np.argsort(-counts, kind="stable")
    hyps = []
    seen = []
    for idx in order[:400]:
        if counts[idx] < 3 or len(hyps) >= n_hypotheses:
            break
        r = np.array([[c[idx], -s[idx]], [s[idx], c[idx]]])
        t = np.array([tx[idx], ty[idx]])
        if any(_close(r, t, r2, t2, 10 * tol, math.radians(8)) for r2, t2 in seen):
            continue
        seen.append((r, t))
        # least squares on the inliers, twice (inliers may grow)
        for _ in range(2):
            q = pb @ r.T + t
            inl = np.sum((q - pa) ** 2, 1) < tol2
            if inl.sum() < 2:
                break
            r, t = kabsch_2d(pb[inl], pa[inl])
        q = pb @ r.T + t
        inl = np.sum((q - pa) ** 2, 1) < tol2
        if any(_close(r, t, r2, t2, 10 * tol, math.radians(8)) for r2, t2, _ in hyps):
            continue
        hyps.append((r, t, inl))
    return hyps


def _ranked(hyps):
    """RANSAC fits, most inliers first (ties keep the order they were found in)."""
    return sorted(hyps, key=lambda h: -int(h[2].sum()))


def _usable(hyps):
    """(R, t) of the fits with at least 3 inliers."""
    return [(r, t) for r, t, inl in hyps if int(inl.sum()) >= 3]


def _turn_between(r1, r2):
    """Angle [rad, 0..pi] between two 2-D rotation matrices."""
    return abs(wrap_angle(math.atan2(r1[1, 0], r1[0, 0]) - math.atan2(r2[1, 0], r2[0, 0])))


def _close(r1, t1, r2, t2, dt, dth):
    return _turn_between(r1, r2) < dth and np.hypot(*(t1 - t2)) < dt


# --------------------------------------------------------------------------- correlative search

def _orientation_histogram(work):
    """Histogram of wall orientations (mod 180 deg, 1-degree bins) from the structure tensor
    (more accurate than raw gradients on rasterised lines), coherence weighted; cached on
    the _Work, so it has one bin count."""
    if work._hist is not None:
        return work._hist
    work._hist = _orientation_histogram_uncached(work, 360)
    return work._hist


def _orientation_histogram_uncached(work, bins):
    img = cv2.GaussianBlur(work.occ.astype(np.float32), (0, 0), 1.5)
    gx = cv2.Scharr(img, cv2.CV_32F, 1, 0)
    gy = cv2.Scharr(img, cv2.CV_32F, 0, 1)
    jxx = cv2.GaussianBlur(gx * gx, (0, 0), 2.0)
    jyy = cv2.GaussianBlur(gy * gy, (0, 0), 2.0)
    jxy = cv2.GaussianBlur(gx * gy, (0, 0), 2.0)
    sel = work.occ
    a, b, c = jxx[sel], jyy[sel], jxy[sel]
    ang = np.mod(0.5 * np.arctan2(2 * c, a - b), np.pi)
    coh = np.hypot(a - b, 2 * c)  # (l1 - l2): large on straight walls, ~0 at corners / blobs
    h = np.bincount(np.minimum((ang / np.pi * bins).astype(int), bins - 1), weights=coh, minlength=bins)
    k = np.array([1.0, 4.0, 6.0, 4.0, 1.0])
    hp = np.concatenate([h[-2:], h, h[:2]])
    return np.convolve(hp, k / k.sum(), mode="valid")


def _rotation_candidates(wa, wb, n_peaks):
    """Rotations of B into A from the circular correlation of the wall
    orientation histograms (Carpin's Hough-spectrum idea), with their 180-deg twins."""
    ha, hb = _orientation_histogram(wa), _orientation_histogram(wb)
    bins = len(ha)
    c = np.real(np.fft.ifft(np.fft.fft(ha) * np.conj(np.fft.fft(hb))))  # c[k]: shift B by k bins
    cand = [k for k in range(bins) if c[k] >= c[k - 1] and c[k] >= c[(k + 1) % bins]]
    cand.sort(key=lambda k: -c[k])
    sep = int(round(bins * 5.0 / 180.0))  # peaks at least 5 deg apart
    peaks = []
    for k in cand:
        if all(min(abs(k - j), bins - abs(k - j)) >= sep for j in peaks):
            peaks.append(k)
        if len(peaks) >= n_peaks:
            break
    out = []
    for k in peaks:
        y0, y1, y2 = c[k - 1], c[k], c[(k + 1) % bins]
        den = y0 - 2 * y1 + y2
        off = 0.5 * (y0 - y2) / den if den < 0 else 0.0
        phi = (k + off) * math.pi / bins
        out += [phi, phi + math.pi]
    return out


class _Coarse:
    """A map at the coarse correlation resolution: wall and free fractions."""

    def __init__(self, work, rc):
        h, w = work.cls.shape
        nw = max(1, int(math.ceil(w * work.sx / rc)))
        nh = max(1, int(math.ceil(h * work.sy / rc)))
        self.rc = rc
        self.occ = np.zeros((nh, nw), np.float32)
        self.free = np.zeros((nh, nw), np.float32)
        for cls_val, arr in ((OCC_C, self.occ), (FREE_C, self.free)):
            rows, cols = np.nonzero(work.cls == cls_val)
            if len(rows) == 0:
                continue
            pts = work.px_to_metric(np.stack([cols, rows], 1).astype(np.float64))
            ci = np.minimum((pts[:, 0] / rc).astype(int), nw - 1)
            ri = np.minimum((pts[:, 1] / rc).astype(int), nh - 1)
            arr += np.bincount(ri * nw + ci, minlength=nh * nw).reshape(nh, nw).astype(np.float32)
        cell = (rc * rc) / (work.sx * work.sy)
        self.occ = np.minimum(self.occ / max(cell, 1.0) * 3.0, 1.0)     # a wall crossing a cell counts fully
        self.free = np.minimum(self.free / max(cell, 1.0), 1.0)
        # points (metric, B side) used when rotating this map
        rows, cols = np.nonzero(self.occ > 0)
        self.occ_pts = np.stack([(cols + 0.5) * rc, (rows + 0.5) * rc], 1)
        self.occ_w = self.occ[rows, cols]
        rows, cols = np.nonzero(self.free > 0.5)
        self.free_pts = np.stack([(cols + 0.5) * rc, (rows + 0.5) * rc], 1)


def _correlation_cell(wa, wb, p):
    """Coarse correlation cell [m]: correlation_cells working cells, coarser
    for large maps so that the correlation images stay small."""
    ext = max(wa.cls.shape[0] * wa.sy, wa.cls.shape[1] * wa.sx, wb.cls.shape[0] * wb.sy, wb.cls.shape[1] * wb.sx)
    return max(p.correlation_cells * wa.res, ext / p.correlation_max_cells)


def _correlative_hypotheses(wa, wb, p, rotations):
    """For each rotation, the best translations by FFT correlation of
    'walls on walls' minus 'walls on the other map's free space'."""
    rc = _correlation_cell(wa, wb, p)
    ca, cb = _Coarse(wa, rc), _Coarse(wb, rc)
    if len(cb.occ_pts) == 0 or not np.any(ca.occ):
        return []
    ha, wa_ = ca.occ.shape
    a_occ_blur = cv2.GaussianBlur(ca.occ, (0, 0), 0.8)
    a_occ = ca.occ.astype(np.float32)
    near_wall = cv2.dilate((ca.occ > 0).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    a_free = np.where(near_wall, 0.0, ca.free).astype(np.float32)
    # B's free space away from its walls
    b_near = cv2.dilate((cb.occ > 0).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    rows, cols = np.nonzero((cb.free > 0.5) & ~b_near)
    cb.free_pts = np.stack([(cols + 0.5) * rc, (rows + 0.5) * rc], 1)
    # B's extent after any rotation fits in its diagonal
    diag = int(math.ceil(math.hypot(*cb.occ.shape))) + 2
    H = cv2.getOptimalDFTSize(ha + diag)
    W = cv2.getOptimalDFTSize(wa_ + diag)
    def dft(img):
        pad = np.zeros((H, W), np.float32)
        pad[:img.shape[0], :img.shape[1]] = img
        return cv2.dft(pad)  # CCS-packed real spectrum

    lam = p.correlation_free_weight
    fa1 = dft(a_occ_blur) - lam * dft(a_free)    # walls of B on A: + walls, - free space
    fa2 = lam * dft(a_occ)                        # free space of B on A's walls: -
    cen_b = 0.5 * np.array(cb.occ.shape[::-1], float) * rc
    hyps = []
    for phi in rotations:
        c, s = math.cos(phi), math.sin(phi)
        r = np.array([[c, -s], [s, c]])
        off = -diag * rc / 2.0
        imgs = []
        for pts, wgt in ((cb.occ_pts, cb.occ_w), (cb.free_pts, None)):
            img = np.zeros((diag, diag), np.float32)
            if len(pts):
                q = (pts - cen_b) @ r.T
                ci = np.clip(((q[:, 0] - off) / rc).astype(int), 0, diag - 1)
                ri = np.clip(((q[:, 1] - off) / rc).astype(int), 0, diag - 1)
                img = np.bincount(ri * diag + ci, weights=wgt, minlength=diag * diag).reshape(
                    diag, diag).astype(np.float32)
            imgs.append(img)
        b_occ, b_free = imgs[0], np.minimum(imgs[1], 1.0)
        spec = cv2.mulSpectrums(fa1, dft(b_occ), 0, conjB=True) - cv2.mulSpectrums(fa2, dft(b_free), 0, conjB=True)
        corr = cv2.idft(spec, flags=cv2.DFT_REAL_OUTPUT | cv2.DFT_SCALE)
        for _ in range(p.translation_peaks):
            k = int(np.argmax(corr))
            sy, sx = divmod(k, W)
            val = float(corr[sy, sx])
            if val <= 0:
                break
            # suppress the neighbourhood of this peak
            yy = (np.arange(sy - 3, sy + 4)) % H
            xx = (np.arange(sx - 3, sx + 4)) % W
            corr[np.ix_(yy, xx)] = -np.inf
            dy = sy if sy < H - diag else sy - H
            dx = sx if sx < W - diag else sx - W
            # B cell k (centre q = off + (k + .5) rc) lands on A cell k + d: a = q - off + d rc
            t = np.array([dx * rc - off, dy * rc - off]) - r @ cen_b
            hyps.append((val, r, t))
    hyps.sort(key=lambda h: -h[0])
    return hyps


def _icp(wa, wb, r, t, params, iterations, n_points, start_d=4.0):
    """Refine (r, t) (B grid metres -> A grid metres) on occupied cells.

    Point-to-point ICP of (a subsample of) B's wall cells on A's wall
    cells; nearest neighbours come from A's distance transform. The
    correspondence gate shrinks from ``start_d`` to 1.5 cells.
    """
    dist, labels, lut = wa.nearest_wall()
    h, w = wa.occ.shape
    pts = wb.occ_pts
    if len(pts) > n_points:
        pts = pts[np.linspace(0, len(pts) - 1, n_points).astype(int)]
    for it in range(iterations):
        max_d = max(1.5, start_d * 0.75 ** it)  # [cells], shrinking
        q = pts @ r.T + t
        px = wa.metric_to_px(q)
        ci, ri = np.rint(px[:, 0]).astype(int), np.rint(px[:, 1]).astype(int)
        inside = (ci >= 0) & (ci < w) & (ri >= 0) & (ri < h)
        ci, ri, src = ci[inside], ri[inside], pts[inside]
        d = dist[ri, ci]
        near = d <= max_d
        if near.sum() < 10:
            break
        tgt = wa.px_to_metric(lut[labels[ri[near], ci[near]]])
        r_new, t_new = kabsch_2d(src[near], tgt)
        dth = abs(math.atan2(r_new[1, 0], r_new[0, 0]) - math.atan2(r[1, 0], r[0, 0]))
        dtt = np.hypot(*(t_new - t))
        r, t = r_new, t_new
        if dth < 1e-5 and dtt < 1e-3 * wa.res and max_d <= 1.5:
            break
    return r, t


def _score(wa, wb, r, t, params):
    """Overlap statistics of B placed in A by (r, t) (grid metres)."""
    empty = {"acceptance": 0.0, "n_both": 0, "wall_match": 0.0, "matched_walls": 0.0,
             "conflicts": 0, "score": 0.0}
    h, w = wa.cls.shape
    # region of A covered by B's known cells (+ margin for the wall tolerance)
    q = wb.known_box @ r.T + t
    qp = wa.metric_to_px(q)
    mg = int(math.ceil(params.wall_tolerance)) + 3
    x0 = max(0, int(math.floor(qp[:, 0].min())) - mg)
    y0 = max(0, int(math.floor(qp[:, 1].min())) - mg)
    x1 = min(w, int(math.ceil(qp[:, 0].max())) + mg + 1)
    y1 = min(h, int(math.ceil(qp[:, 1].max())) + mg + 1)
    if x1 <= x0 or y1 <= y0:
        return empty
    # affine from A pixel to B pixel (inverse map for warpAffine), for the ROI
    sa = np.diag([wa.sx, wa.sy])
    sb_inv = np.diag([1.0 / wb.sx, 1.0 / wb.sy])
    m = sb_inv @ r.T @ sa
    off = sb_inv @ (r.T @ (sa @ np.array([0.5, 0.5]) - t)) - 0.5 + m @ np.array([x0, y0], float)
    aff = np.hstack([m, off[:, None]]).astype(np.float64)
    bw = cv2.warpAffine(wb.cls, aff, (x1 - x0, y1 - y0), flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
                        borderMode=cv2.BORDER_CONSTANT, borderValue=UNKNOWN_C)
    a = wa.cls[y0:y1, x0:x1]
    both = (a != UNKNOWN_C) & (bw != UNKNOWN_C)
    n_both = int(both.sum())
    agree = int(np.count_nonzero(both & (a == bw)))
    acceptance = agree / n_both if n_both else 0.0
    # walls with tolerance: B walls in A's known area near A walls, and vice versa
    dist_a = wa.nearest_wall()[0][y0:y1, x0:x1]
    b_occ = (bw == OCC_C) & (a != UNKNOWN_C)
    b_match = int(np.count_nonzero(b_occ & (dist_a <= params.wall_tolerance)))
    dist_b = _distance_to(bw == OCC_C)
    a_occ = (a == OCC_C) & (bw != UNKNOWN_C)
    a_match = int(np.count_nonzero(a_occ & (dist_b <= params.wall_tolerance)))
    if params.wall_edge_unknown:
        # unmatched walls next to the other map's unknown cells are neither for nor against
        unk_a = wa.nearest_unknown()[y0:y1, x0:x1]
        unk_b = _distance_to(bw == UNKNOWN_C)
        n_b_occ = b_match + int(np.count_nonzero(b_occ & (dist_a > params.wall_tolerance)
                                                 & (unk_a > params.wall_tolerance)))
        n_a_occ = a_match + int(np.count_nonzero(a_occ & (dist_b > params.wall_tolerance)
                                                 & (unk_b > params.wall_tolerance)))
    else:
        n_b_occ, n_a_occ = int(b_occ.sum()), int(a_occ.sum())
    # hard conflicts: a wall of one map lying in the other's free space, away from its walls
    # (and, as for the wall match, away from its unknown cells: the other map's free cells
    # run up to a wall it lost)
    b_in_free = b_occ & (a == FREE_C) & (dist_a > params.wall_tolerance + 1)
    a_in_free = a_occ & (bw == FREE_C) & (dist_b > params.wall_tolerance + 1)
    if params.wall_edge_unknown and params.conflict_edge_unknown:
        b_in_free &= unk_a > params.wall_tolerance
        a_in_free &= unk_b > params.wall_tolerance
    b_conf, a_conf = int(np.count_nonzero(b_in_free)), int(np.count_nonzero(a_in_free))
    denom = n_b_occ + n_a_occ
    wall_match = (b_match + a_match) / denom if denom else 0.0
    # evidence (matched wall cells) discounted steeply by the disagreement ratios
    score = 0.5 * (b_match + a_match) * wall_match ** 8 * acceptance ** 16
    return {"acceptance": acceptance, "n_both": n_both, "wall_match": wall_match,
            "matched_walls": 0.5 * (b_match + a_match), "conflicts": b_conf + a_conf,
            "score": score}


class _Maps:
    """Both maps at the working resolution (and at twice its cell size), and the evidence a
    placement of B in A needs: what judging a placement takes, wherever it was found."""

    def __init__(self, grid_a, grid_b, p):
        self.grid_a, self.grid_b, self.p = grid_a, grid_b, p
        self.res_w = res_w = p.working_resolution or max(grid_a.resolution, grid_b.resolution,
                                                         p.min_working_resolution)
        self.wa, self.wb = _Work(grid_a, res_w, p), _Work(grid_b, res_w, p)
        self.empty = len(self.wa.occ_pts) < 10 or len(self.wb.occ_pts) < 10
        if self.empty:
            return
        self.wa2, self.wb2 = self.wa.coarsened(2, p), self.wb.coarsened(2, p)  # histograms, pre-ranking
        # evidence needed: absolute for large maps, relative to the smaller map for small ones
        self.walls_a, self.walls_b = len(self.wa.occ_pts) * res_w, len(self.wb.occ_pts) * res_w
        self.known_a = float(np.count_nonzero(self.wa.cls)) * self.wa.sx * self.wa.sy
        self.known_b = float(np.count_nonzero(self.wb.cls)) * self.wb.sx * self.wb.sy
        self.walls_small, known_small = min(self.walls_a, self.walls_b), min(self.known_a, self.known_b)
        self.need_walls = max(p.min_matched_wall_floor_m,
                              min(p.min_matched_wall_m, p.min_matched_wall_frac * self.walls_small))
        self.need_overlap = min(p.min_overlap_m2, p.min_overlap_frac * known_small)

    def overlap_m2(self, sc, work=None):
        """Area known in both maps [m^2] of a :func:`_score` dict computed on ``work`` (wa or wa2)."""
        work = work or self.wa
        return sc["n_both"] * work.sx * work.sy


class _Pair(_Maps):
    """One alignment's working state: the maps (:class:`_Maps`), the cross-checked feature
    matches and the RANSAC fits of them."""

    def __init__(self, grid_a, grid_b, p):
        super().__init__(grid_a, grid_b, p)
        if self.empty:
            return
        res_w = self.res_w
        ka, anga, da, norm = _detect(self.wa, p)
        kb, angb, db, _ = _detect(self.wb, p)
        matcher = cv2.BFMatcher(norm, crossCheck=True)
        matches = matcher.match(da, db) if da is not None and db is not None else []
        self.n_matches = len(matches)
        qi = np.array([m.queryIdx for m in matches], int)
        ti = np.array([m.trainIdx for m in matches], int)
        self.pa, self.pb = (ka[qi], kb[ti]) if self.n_matches else (np.zeros((0, 2)), np.zeros((0, 2)))
        ang_d = anga[qi] - angb[ti] if (p.detector == "orb" and self.n_matches) else None
        self.tol = p.ransac_tolerance * res_w
        # one RANSAC run for both passes: the second chance's further fits continue
        # the first pass' (the first n_hypotheses found are the first pass' fits)
        n_more = p.fallback_n_hypotheses if p.fallback and p.fallback_n_hypotheses > p.n_hypotheses else 0
        hyps = (_ransac(self.pa, self.pb, ang_d, self.tol, p, np.random.default_rng(p.seed),
                        max(p.n_hypotheses, n_more)) if self.n_matches >= 2 else [])
        self.feature_hyps = _usable(_ranked(hyps[:p.n_hypotheses]))
        # the second chance's: those ranking below the first n_hypotheses among all the fits
        self.more_feature_hyps = _usable(_ranked(hyps)[p.n_hypotheses:]) if n_more else []
        self._quick = None

    def sliver(self, sc, work=None):
        """Is the overlap of a :func:`_score` dict (on ``work``) too small to be accepted?
        (walls laid on walls back to back, their free spaces apart: a high, perfect score
        from a sliver of overlap)"""
        return self.overlap_m2(sc, work) < self.need_overlap

    def rank_key(self, row):
        """Sort key of an :meth:`evaluate` row, best first: a sliver ranks below every
        placement that could be accepted."""
        return (self.sliver(row[4]), -row[0])

    def quick_scorer(self, r, t):
        """A function (r, t) -> :func:`_score`'s score for placements near (r, t),
        from look-ups of points (B's walls in A, A's walls near B's known box in
        B, a sample of B's known cells in A) instead of warping B."""
        wa, wb, tol = self.wa, self.wb, self.p.wall_tolerance
        if self._quick is None:
            rows, cols = np.nonzero(wb.cls != UNKNOWN_C)
            sel = np.linspace(0, len(rows) - 1, min(len(rows), 8000)).astype(int)
            dist_b = _distance_to(wb.occ)
            self._quick = (wb.px_to_metric(np.stack([cols[sel], rows[sel]], 1).astype(np.float64)),
                           wb.cls[rows[sel], cols[sel]], dist_b)
        known_b, cls_b, dist_b = self._quick
        dist_a = wa.nearest_wall()[0]
        box = wb.known_box @ r.T + t
        mg = 10 * self.res_w
        lo, hi = box.min(0) - mg, box.max(0) + mg
        a_pts = wa.occ_pts[np.all((wa.occ_pts >= lo) & (wa.occ_pts <= hi), axis=1)]

        def look(work, pts):
            px = np.rint(work.metric_to_px(pts)).astype(int)
            h, w = work.cls.shape
            ok = (px[:, 0] >= 0) & (px[:, 0] < w) & (px[:, 1] >= 0) & (px[:, 1] < h)
            ci, ri = px[ok, 0], px[ok, 1]
            return ok, ri, ci, work.cls[ri, ci]

        edge = self.p.wall_edge_unknown
        unk_a, unk_b = (wa.nearest_unknown(), wb.nearest_unknown()) if edge else (None, None)

        def walls(work, pts, dist, unk):
            """(counted, matched) walls of the other map at ``pts`` on ``work``"""
            _, ri, ci, cls = look(work, pts)
            kn = cls != UNKNOWN_C
            match = kn & (dist[ri, ci] <= tol)
            if edge:  # as _score: unmatched walls next to unknown cells do not count
                kn = match | (kn & (unk[ri, ci] > tol))
            return int(kn.sum()), int(np.count_nonzero(match))

        def score(r, t):
            n_b, m_b = walls(wa, wb.occ_pts @ r.T + t, dist_a, unk_a)   # B's walls in A
            n_a, m_a = walls(wb, (a_pts - t) @ r, dist_b, unk_b)        # A's walls in B
            ok, _, _, ca = look(wa, known_b @ r.T + t)          # B's known cells in A
            both = ca != UNKNOWN_C
            n_both = int(both.sum())
            if n_both == 0 or n_a + n_b == 0:
                return 0.0
            acceptance = np.count_nonzero(both & (ca == cls_b[ok])) / n_both
            wall_match = (m_a + m_b) / (n_a + n_b)
            return 0.5 * (m_a + m_b) * wall_match ** 8 * acceptance ** 16
        return score

    def _fits(self, r, t, tol):
        q = self.pb @ r.T + t
        return np.sum((q - self.pa) ** 2, 1) < tol * tol

    def inlier_mask(self, r, t):
        """Which cross-checked feature matches support placement (r, t): those it fits within
        the RANSAC tolerance or, if more, those of the matches within twice the tolerance that
        their own least-squares fit fits within it, when that fit is the same placement (it
        moves those matches by at most the tolerance on average and turns by at most
        ``degeneracy_turn_deg``). The placement is the walls' best fit; on a bent map the
        features' own best fit lies a cell or two beside it, and a count at the walls' fit
        alone would lose the matches at the edge of the tolerance."""
        if not len(self.pa):
            return np.zeros(0, bool)
        mask = self._fits(r, t, self.tol)
        if not self.p.inlier_refit:
            return mask
        near = self._fits(r, t, 2.0 * self.tol)
        if np.count_nonzero(near) >= 3:
            r2, t2 = kabsch_2d(self.pb[near], self.pa[near])
            moved = np.sqrt(np.sum((self.pb[near] @ (r2 - r).T + (t2 - t)) ** 2, 1)).mean()
            if moved <= self.tol and _turn_between(r2, r) <= math.radians(self.p.degeneracy_turn_deg):
                refit = self._fits(r2, t2, self.tol) & near
                if np.count_nonzero(refit) > np.count_nonzero(mask):
                    return refit
        return mask

    def evaluate(self, r, t, source):
        """[score, r, t, feature inliers, score dict, source] of one placement at full resolution."""
        n_inl = int(np.count_nonzero(self.inlier_mask(r, t)))
        sc = _score(self.wa, self.wb, r, t, self.p)
        return [sc["score"], r, t, n_inl, sc, source]


def _correlation_candidates(c, p, source):
    """(r, t, ICP gate [cells], source) of the correlative search with ``p``'s
    rotation peaks, fan, translation peaks, free-space penalty and cell; the ICP gate is
    twice that cell."""
    if not p.correlative:
        return []
    rots = _rotation_candidates(c.wa2, c.wb2, p.rotation_peaks)
    # the histogram peaks are off by a degree or two on bent or sparse maps:
    # also try a small fan around each
    fan = math.radians(p.rotation_fan_deg)
    rots += [r_ + k * fan for r_ in rots for k in range(-p.rotation_fan, p.rotation_fan + 1) if k]
    rots += [math.atan2(r[1, 0], r[0, 0]) for r, _ in c.feature_hyps[:2]]
    corr = _correlative_hypotheses(c.wa, c.wb, p, rots)[:p.n_correlative]
    gate = 2.0 * _correlation_cell(c.wa, c.wb, p) / c.res_w
    return [(r, t, gate, source) for _, r, t in corr]


def _primary_candidates(c, p):
    """(r, t, ICP gate [cells], source) of the feature fits and the correlative search."""
    return [(r, t, 4.0, "features") for r, t in c.feature_hyps] + _correlation_candidates(c, p, "correlation")


def _fallback_candidates(c, p):
    """Candidates of the second chance, in groups ranked apart (each group has its own
    full-scoring budget): the further RANSAC fits and a correlative search with a lighter
    free-space penalty (on partial, noisy overlaps the heavy one suppresses the true
    translation) and more rotation and translation peaks; and the same search again on a
    finer cell (the first pass' cell is span / correlation_max_cells or correlation_cells
    working cells, 0.3-0.4 m on large maps, where dense walls anywhere outscore a small true
    overlap)."""
    q = replace(p, correlation_free_weight=p.fallback_free_weight, rotation_peaks=p.fallback_rotation_peaks,
                rotation_fan=p.fallback_rotation_fan, translation_peaks=p.fallback_translation_peaks,
                n_correlative=p.fallback_n_correlative)
    groups = [[(r, t, 4.0, "features2") for r, t in c.more_feature_hyps] + _correlation_candidates(c, q, "correlation2")]
    fine = replace(q, correlation_max_cells=p.fallback_correlation_max_cells, correlation_cells=p.fallback_correlation_cells)
    if p.fallback_correlation_max_cells > 0 and _correlation_cell(c.wa, c.wb, fine) < _correlation_cell(c.wa, c.wb, q):
        groups.append(_correlation_candidates(c, fine, "correlation3"))
    return groups


def _rank_fallback(c, p, seen):
    """The second chance's candidates refined and scored (:func:`_rank`, group by group)."""
    return [row for g in _fallback_candidates(c, p) for row in _rank(c, g, p, seen)]


def _rank(c, cands, p, seen=None):
    """Refine and score candidates: coarse ICP of each, pre-ranking at twice
    the cell size, full scores of the best ``n_full_score`` (as ranked by
    :meth:`_Pair.rank_key`, and by score alone), full ICP and polish of the best
    two (both ways). Placements within 3 cells and 2 deg of one already in
    ``seen`` (a list of (pre-score, r, t, source, sliver), extended
    here) are dropped. Returns the scored list (:meth:`_Pair.evaluate` rows),
    best first by :meth:`_Pair.rank_key`."""
    seen = [] if seen is None else seen
    pre = []
    for r, t, d0, source in cands:
        if p.refine:  # coarse ICP for every hypothesis
            r, t = _icp(c.wa, c.wb, r, t, p, iterations=8, n_points=800, start_d=d0)
        if is_proper_rotation(r) and np.all(np.isfinite(t)):
            if any(_close(r, t, s_[1], s_[2], 3 * c.res_w, math.radians(2)) for s_ in seen):
                continue
            sc2 = _score(c.wa2, c.wb2, r, t, p)
            s_ = (sc2["score"], r, t, source, c.sliver(sc2, c.wa2))
            seen.append(s_)
            pre.append(s_)
    # pre-ranked at twice the cell size, the best few scored fully: the best few of all
    # (possible runner-ups) and the best few of those whose overlap could be accepted
    by_score = sorted(pre, key=lambda s: -s[0])[:p.n_full_score]
    by_rank = sorted(pre, key=lambda s: (s[4], -s[0]))[:p.n_full_score]
    chosen = by_rank + [s_ for s_ in by_score if not any(s_ is q for q in by_rank)]
    scored = [c.evaluate(r, t, source) for _, r, t, source, _ in chosen]
    # full ICP and polish for the best two (as rank_key) and the best two by score
    scored.sort(key=c.rank_key)
    top = sorted(range(len(scored)), key=lambda k: -scored[k][0])[:2]
    top = list(range(min(2, len(scored)))) + [k for k in top if k >= 2]
    if p.refine:
        for k in top:
            r, t = _icp(c.wa, c.wb, scored[k][1], scored[k][2], p, iterations=p.icp_iterations,
                        n_points=3000, start_d=2.5)
            if is_proper_rotation(r) and np.all(np.isfinite(t)):
                scored[k] = c.evaluate(r, t, scored[k][5])
    if p.polish:
        for k in top:
            scored[k] = _polish(c, scored[k], p)
    scored.sort(key=c.rank_key)
    return scored


def _polish(c, row, p):
    """Pattern search of the placement on its score, from a step of one working
    cell (and the turn moving B's walls by one cell) down to a quarter: ICP
    pulls walls seen from different sides or partly lost towards each other and
    may settle a cell or two beside the placement that explains the maps best.
    The search runs on :meth:`_Pair.quick_scorer` (the score from look-ups of
    points, no warping); the result is kept if its full score is higher."""
    r0, t0 = row[1], row[2]
    # turns pivot about B's walls on the overlap (B's walls that fall on A's known
    # cells): a turn about a centroid far from the overlap would shift the overlap
    q = c.wb.occ_pts @ r0.T + t0
    px = np.rint(c.wa.metric_to_px(q)).astype(int)
    h, w = c.wa.cls.shape
    ins = (px[:, 0] >= 0) & (px[:, 0] < w) & (px[:, 1] >= 0) & (px[:, 1] < h)
    ins[ins] = c.wa.cls[px[ins, 1], px[ins, 0]] != UNKNOWN_C
    pts = c.wb.occ_pts[ins] if ins.sum() >= 10 else c.wb.occ_pts
    cen = pts.mean(0)
    rad = float(np.sqrt(np.mean(np.sum((pts - cen) ** 2, 1))))
    r1, t1, _ = _pattern_search(c.quick_scorer(r0, t0), r0, t0, lambda r, t: r @ cen + t,
                                lambda d: math.atan2(d, max(rad, d)), c.res_w, 1.0, 0.25,
                                p.polish_max_evals, 1e-6)
    if r1 is r0:
        return row
    new = c.evaluate(r1, t1, row[5])
    return new if new[0] > row[0] else row


def _pattern_search(value, r, t, pivot, turn, res_w, step, min_step, max_evals, rel):
    """Maximise ``value(r, t)`` by a pattern search from placement (r, t): shifts of ``step``
    working cells along x and y and turns of ``turn(d)`` about ``pivot(r, t)`` (d the shift
    [m]); the first move that raises the value by more than ``rel`` of it is taken, and a
    round without one halves the step, down to ``min_step`` cells or ``max_evals``
    evaluations. Returns (r, t, value); r is the same object if nothing moved."""
    best = value(r, t)
    evals = 0
    while step >= min_step - 1e-12 and evals < max_evals:
        d = step * res_w
        a = turn(d)
        piv = pivot(r, t)
        moved = False
        for dx, dy, da in ((d, 0, 0), (-d, 0, 0), (0, d, 0), (0, -d, 0), (0, 0, a), (0, 0, -a)):
            cs, sn = math.cos(da), math.sin(da)
            rr = np.array([[cs, -sn], [sn, cs]])
            r1, t1 = rr @ r, rr @ (t - piv) + piv + np.array([dx, dy])
            v = value(r1, t1)
            evals += 1
            if v > best + rel * abs(best):
                best, r, t, moved = v, r1, t1, True
                break
        if not moved:
            step *= 0.5
    return r, t, best


def _degeneracy(c, r, t, score, p):
    """Does the evidence of placement (r, t) (``score``) survive shifting B along the main
    wall directions or turning it? (a corridor slid along itself does). Returns (the largest
    fraction of the score a perturbed placement keeps, that of the turns alone, the turn [rad])."""
    wa, wb, res_w = c.wa, c.wb, c.res_w
    degeneracy = turn_degeneracy = 0.0
    turn = 0.0
    if score > 0 and p.degeneracy_shift_m > 0:
        hist = _orientation_histogram(c.wa2)
        phi = (int(np.argmax(hist)) + 0.5) * math.pi / len(hist)
        d = p.degeneracy_shift_m
        cen = wb.occ_pts.mean(0) @ r.T + t
        perturb = []
        for ang in (phi, phi + math.pi / 2):
            for sgn in (-1.0, 1.0):
                perturb.append((np.eye(2), sgn * d * np.array([math.cos(ang), math.sin(ang)])))
        n_shifts = len(perturb)
        # the turn moves B's walls (at their RMS distance from their centroid)
        # by at least degeneracy_turn_cells: in a small map a fixed small turn
        # would stay within the wall tolerance and prove nothing
        rad = float(np.sqrt(np.mean(np.sum((wb.occ_pts - wb.occ_pts.mean(0)) ** 2, 1))))
        turn = max(math.radians(p.degeneracy_turn_deg), math.atan2(p.degeneracy_turn_cells * res_w, max(rad, 1e-6)))
        for dth in (-turn, turn):
            c_, s_ = math.cos(dth), math.sin(dth)
            rr = np.array([[c_, -s_], [s_, c_]])
            perturb.append((rr, cen - rr @ cen))
        for k_, (rr, dt) in enumerate(perturb):
            sc2 = _score(wa, wb, rr @ r, rr @ t + dt, p)
            degeneracy = max(degeneracy, sc2["score"] / score)
            if k_ >= n_shifts:
                turn_degeneracy = max(turn_degeneracy, sc2["score"] / score)
    return degeneracy, turn_degeneracy, turn


def _decide(c, scored, p, need_walls=None):
    """Validate the best of ``scored`` (the others are its possible runner-ups):
    an AlignResult, ok or with the reasons of its rejection. ``need_walls`` [m]: the
    matched walls needed (default: the pair's, ``c.need_walls``)."""
    wa, wb, res_w, grid_a, grid_b = c.wa, c.wb, c.res_w, c.grid_a, c.grid_b
    _, r, t, n_inl, sc, source = scored[0]
    walls_a, walls_b, known_a, known_b = c.walls_a, c.walls_b, c.known_a, c.known_b
    walls_small, need_overlap = c.walls_small, c.need_overlap
    need_walls = c.need_walls if need_walls is None else need_walls
    # distinct placements (hypotheses may converge to the same pose after ICP); the
    # list is ranked by rank_key, so a sliver of overlap scoring higher may follow
    others = [s for s in scored[1:] if not _close(r, t, s[1], s[2], 5 * res_w, math.radians(3))]
    if p.same_inliers_frac > 0 and n_inl >= p.min_inliers:
        # a placement held by the same feature correspondences as the best (most of the
        # best's inliers and most of its own), turned from it by at most the degeneracy
        # test's turn, is the same hypothesis settled a little apart (ICP on a bent map),
        # not another explanation
        mine = c.inlier_mask(r, t)

        def same(s):
            theirs = c.inlier_mask(s[1], s[2])
            shared = np.count_nonzero(mine & theirs)
            return (shared >= max(p.min_inliers, p.same_inliers_frac * n_inl,
                                  p.same_inliers_frac * np.count_nonzero(theirs))
                    and _turn_between(s[1], r) <= math.radians(p.degeneracy_turn_deg))
        others = [s for s in others if not same(s)]
    # the runner-up: the best-scoring distinct placement that is a credible alternative
    # (it explains a fair amount of wall itself; for a placement the features support, it
    # is not a sliver without feature support of its own either: walls laid back to back
    # on a sliver of overlap score high, undiscounted, but are no other explanation of the
    # maps; dense evidence alone must still beat them)
    slivers_count = n_inl < p.min_inliers or not p.supported_ignores_slivers
    alts = [s for s in others if s[4]["matched_walls"] * res_w >= p.ambiguity_min_wall_frac * need_walls
            and (slivers_count or s[3] >= p.min_inliers or not c.sliver(s[4]))]
    runner = max(alts, key=lambda s: s[0]) if alts else None
    # dense evidence alone (few feature inliers) must also be the best there is: no
    # distinct placement, not even one laid on a sliver of overlap, may score higher
    outscored = any(s[0] > sc["score"] for s in others)
    runner_ratio = (runner[0] / sc["score"]) if (runner is not None and sc["score"] > 0) else 0.0
    # the stricter ambiguity test of dense-only acceptances counts distinct alternatives
    # only: a runner-up whose own evidence is degenerate (one straight wall laid on another,
    # which slides along it) is a wall coincidence, not another placement of the maps
    dense_ratio = 0.0
    for s in sorted(alts, key=lambda s: -s[0]):
        if sc["score"] <= 0 or s[0] <= p.dense_only_ambiguity * sc["score"]:
            break
        if _degeneracy(c, s[1], s[2], s[0], p)[0] <= p.max_degeneracy:
            dense_ratio = s[0] / sc["score"]
            break
    degeneracy, turn_degeneracy, turn = _degeneracy(c, r, t, sc["score"], p)

    def to_map(r_, t_):
        return _grid_to_map(grid_a, grid_b, r_, t_)

    m = to_map(r, t)
    x, y, th = matrix_to_pose(m)
    overlap_m2 = c.overlap_m2(sc)
    res = AlignResult(False, x, y, wrap_angle(th), n_inl, sc["acceptance"], 0.0, "",
                      sc["wall_match"], overlap_m2, c.n_matches,
                      extra={"score": sc["score"], "conflicts": sc["conflicts"],
                             "matched_walls": sc["matched_walls"],
                             "runner_up_score": runner[0] if runner else None,
                             "working_resolution": res_w, "hypotheses": len(scored),
                             "source": source, "degeneracy": degeneracy,
                             "turn_degeneracy": turn_degeneracy, "turn_deg": math.degrees(turn),
                             "walls_a_m": walls_a, "walls_b_m": walls_b, "known_a_m2": known_a, "known_b_m2": known_b,
                             "runner_ratio": runner_ratio, "dense_runner_ratio": dense_ratio, "outscored": outscored,
                             "candidates": [(s_[0], matrix_to_pose(to_map(s_[1], s_[2])), s_[3], s_[4], s_[5])
                                            for s_ in scored]})
    walls_m = sc["matched_walls"] * res_w
    res.extra.update(need_walls_m=need_walls, need_overlap_m2=need_overlap)
    reasons, failed = [], []   # the messages, and the names of the tests failed

    def fail(test, message):
        failed.append(test)
        reasons.append(message)

    if not is_proper_rotation(m[:2, :2]):
        fail("rotation", "not a proper rotation")
    if n_inl < p.min_inliers:
        # few feature inliers (e.g. found by the correlative search): only
        # overwhelming, sharp and unambiguous dense evidence may stand in
        walls_needed = min(p.dense_only_wall_factor * p.min_matched_wall_m,
                           max(need_walls, p.dense_only_wall_frac * walls_small))
        strong = ((walls_m >= walls_needed
                   or (walls_m >= need_walls and sc["score"] * res_w >= p.dense_only_score_factor * p.min_score_m
                       and degeneracy <= p.dense_only_score_degeneracy and n_inl >= p.dense_only_score_inliers))
                  and degeneracy <= p.dense_only_max_degeneracy and dense_ratio <= p.dense_only_ambiguity
                  and not outscored)
        if not strong:
            fail("inliers", "inliers %d < %d, and not the dense-only evidence that may stand in (matched "
                 "walls %.1f m where %.1f m are needed, or a sharp, unambiguous score on %.1f m; "
                 "degeneracy %.2f, at most %.2f; runner-up ratio %.2f, at most %.2f%s)"
                 % (n_inl, p.min_inliers, walls_m, walls_needed, need_walls, degeneracy,
                    p.dense_only_max_degeneracy, dense_ratio, p.dense_only_ambiguity,
                    "; outscored by another placement" if outscored else ""))
    # many feature correspondences agreeing on one sharp, unambiguous placement
    # vouch for it even where the maps' walls disagree a lot (cluttered rooms
    # mapped from different places): the wall-match, discounted-evidence and
    # conflict tests are then waived
    rich = (n_inl >= p.rich_inliers and walls_m >= 2.0 * need_walls and degeneracy <= p.rich_max_degeneracy
            and runner_ratio <= p.dense_only_ambiguity)
    # enough feature inliers on a sharp, unambiguous placement: less discounted
    # evidence suffices (bent maps match fewer of their walls within the tolerance)
    supported = (n_inl >= p.min_inliers and degeneracy <= p.rich_max_degeneracy
                 and runner_ratio <= p.dense_only_ambiguity)
    min_score = p.min_score_m * (p.supported_score_factor if supported else 1.0)
    res.extra["feature_rich"] = rich
    if sc["acceptance"] < p.min_acceptance:
        fail("acceptance", "acceptance %.3f < %.3f" % (sc["acceptance"], p.min_acceptance))
    if sc["wall_match"] < p.min_wall_match and not rich:
        fail("wall_match", "wall match %.3f < %.3f" % (sc["wall_match"], p.min_wall_match))
    if sc["score"] * res_w < min_score and not rich:
        fail("evidence", "discounted evidence %.1f m < %.1f" % (sc["score"] * res_w, min_score))
    if overlap_m2 < need_overlap:
        fail("overlap", "overlap %.1f m^2 < %.1f" % (overlap_m2, need_overlap))
    if walls_m < need_walls:
        fail("walls", "matched walls %.1f m < %.1f" % (walls_m, need_walls))
    if sc["conflicts"] > p.max_conflict_ratio * max(sc["matched_walls"], 1.0) and not rich:
        fail("conflicts", "conflicts %d > %.2f x %.0f matched wall cells"
                       % (sc["conflicts"], p.max_conflict_ratio, sc["matched_walls"]))
    if degeneracy > p.max_degeneracy:
        fail("degenerate", "degenerate: a shifted/turned placement keeps %.0f%% of the evidence" % (100 * degeneracy))
    if runner is not None and sc["score"] > 0 and runner[0] >= p.ambiguity_ratio * sc["score"]:
        fail("ambiguous", "ambiguous: runner-up scores %.0f vs %.0f" % (runner[0], sc["score"]))
    res.ok = not reasons
    res.reason = "; ".join(reasons)
    res.extra["failed"] = failed
    res.placement = (r, t)
    return res


def _best_score(c, p):
    """The best score of any placement of c's B in c's A that is not a sliver of overlap,
    over the hypotheses of both of :func:`align`'s passes (the second chance always runs
    here, as it does in align after a rejection)."""
    if c.empty:
        return 0.0
    seen = []
    scored = _rank(c, _primary_candidates(c, p), p, seen)
    if p.fallback:
        scored += _rank_fallback(c, p, seen)
    return max((s[0] for s in scored if not c.sliver(s[4])), default=0.0)


def _decoy_test(c, scored, res, p):
    """``res``, the decision on ``scored``, rejected: if its only reasons are its matched
    walls (or the dense-only path that needs them), it is validated again on
    ``decoy_wall_factor`` x the needed walls, and accepted only if sharp, unambiguous and
    ``decoy_ratio`` times better than the best placement of B's mirror image in A (a map
    with B's walls, corridors and rooms that has no true placement in A: how well such a
    map fits A by coincidence). Returns (the accepted result or None, the decoy's best
    score or None if the decoy was not searched); ``res`` is not changed."""
    if not set(res.extra["failed"]) <= {"walls", "inliers"}:
        return None, None
    relaxed = _decide(c, scored, p, need_walls=p.decoy_wall_factor * c.need_walls)
    ex = relaxed.extra
    if not (relaxed.ok and ex["degeneracy"] <= p.rich_max_degeneracy and ex["runner_ratio"] <= p.dense_only_ambiguity):
        return None, None
    gb = c.grid_b
    mirror = Grid(np.ascontiguousarray(gb.data[:, ::-1]), gb.resolution, gb.origin)
    decoy = _best_score(_Pair(c.grid_a, mirror, p), p)
    if ex["score"] < p.decoy_ratio * decoy:
        return None, decoy
    ex.update(decoy_score=decoy, accepted_on="decoy", need_walls_strict_m=c.need_walls)
    return relaxed, decoy


def _grid_to_map(grid_a, grid_b, r, t):
    """Pose (3x3) of B's map frame in A's map frame from the placement (r, t) of B's grid in
    A's grid metres: O_A * T_grid * O_B^-1."""
    tg = np.eye(3)
    tg[:2, :2], tg[:2, 2] = r, t
    return pose_to_matrix(*grid_a.origin) @ tg @ np.linalg.inv(pose_to_matrix(*grid_b.origin))


def _fine(c, r0, t0, score0, p):
    """Sub-cell refinement of an accepted placement (r0, t0). The validation's score counts
    walls within ``wall_tolerance`` (1.5 cells): a plateau on which a placement may rest a
    third of a cell (at B's walls) off the best fit, 0.35 deg apart on noise-free simulated
    maps. The walls of each map within ``fine_select`` cells of the other's walls at (r0, t0)
    (a fixed set: both directions, on the overlap) are fitted to the other's walls on bilinear
    distance fields, with a Cauchy loss of scale ``fine_robust`` cells (a wall seen from one
    side only, a cell beside the other map's, does not pull), by a pattern search in steps of
    ``fine_step`` cells (one: the plateau's scale) down to 1/64 (turns about those walls'
    centroid, moving them as far). The cost is symmetric in the two maps; a first step of a
    quarter cell could stop in a local minimum, and the two ways of one pair then came out
    up to 0.4 deg apart. The result is kept only if B's walls moved by at most the wall
    tolerance and the validated score (``score0``, that of (r0, t0)) keeps ``fine_min_score``
    of its value; otherwise (r0, t0) is returned."""
    wa, wb, res_w = c.wa, c.wb, c.res_w
    tol = p.wall_tolerance

    fa, fb = wa.nearest_wall()[0], wb.nearest_wall()[0]

    def sample(f, work, pts):
        px = work.metric_to_px(pts).astype(np.float32)
        return cv2.remap(f, px[:, 0].reshape(1, -1), px[:, 1].reshape(1, -1), cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_CONSTANT, borderValue=float(tol) * 4).ravel()

    sel = p.fine_select
    b_pts = wb.occ_pts[sample(fa, wa, wb.occ_pts @ r0.T + t0) <= sel]
    a_pts = wa.occ_pts[sample(fb, wb, (wa.occ_pts - t0) @ r0) <= sel]
    if len(b_pts) + len(a_pts) < 20:
        return r0, t0
    cap = p.fine_cap
    c2 = p.fine_robust ** 2

    def cost(r, t):
        d = np.concatenate([np.minimum(sample(fa, wa, b_pts @ r.T + t), cap),
                            np.minimum(sample(fb, wb, (a_pts - t) @ r), cap)])
        d2 = d * d
        return float(np.mean(d2 / (d2 + c2)) if c2 > 0 else np.mean(d2))

    walls_in_a = np.vstack([b_pts @ r0.T + t0, a_pts]) if len(a_pts) else b_pts @ r0.T + t0
    piv = walls_in_a.mean(0)
    rad = max(float(np.sqrt(np.mean(np.sum((walls_in_a - piv) ** 2, 1)))), res_w)
    r, t, _ = _pattern_search(lambda r_, t_: -cost(r_, t_), r0, t0, lambda r_, t_: piv,
                              lambda d: d / rad, res_w, p.fine_step, 1.0 / 64, p.fine_max_evals, 1e-9)
    # how far did the walls move?
    moved_walls = np.sqrt(np.mean(np.sum((b_pts @ r.T + t - (b_pts @ r0.T + t0)) ** 2, 1))) if len(b_pts) else 0.0
    if moved_walls > tol * res_w:
        return r0, t0
    if _score(wa, wb, r, t, p)["score"] < p.fine_min_score * score0:
        return r0, t0
    return r, t


def align(grid_a, grid_b, params=None):
    """Pose of grid_b's map frame in grid_a's map frame.

    Args:
        grid_a, grid_b: mapio.Grid (any resolution and origin).
        params: AlignParams (defaults if None).
    Returns:
        AlignResult; ``ok`` is False (with ``reason``) when no trustworthy
        alignment exists, in which case x, y, theta are the best rejected
        hypothesis (or zeros) and must not be used.
    """
    p = params or AlignParams()
    t0 = time.perf_counter()

    def done(res):
        res.ms = (time.perf_counter() - t0) * 1000.0
        return res

    for name, g in (("A", grid_a), ("B", grid_b)):
        if g.width == 0 or g.height == 0:   # (OpenCV's labelling of an empty image crashes)
            return done(AlignResult(False, reason="map %s has no cells (%d x %d)" % (name, g.width, g.height)))
    c = _Pair(grid_a, grid_b, p)
    if c.empty:
        return done(AlignResult(False, reason="a map has (almost) no occupied cells"))
    seen = []
    scored = _rank(c, _primary_candidates(c, p), p, seen)
    res = _decide(c, scored, p) if scored else None
    last = res   # the decision on all the hypotheses ranked
    fell_back = False
    if (res is None or not res.ok) and p.fallback:
        # second chance: further hypotheses, ranked and validated together with
        # the first pass' ones (which stay possible runner-ups)
        more = _rank_fallback(c, p, seen)
        if more:
            fell_back = True
            scored = sorted(scored + more, key=c.rank_key)
            last = _decide(c, scored, p)
            if last.ok or res is None:
                res = last
    if res is None:
        return done(AlignResult(False, matches=c.n_matches, reason="no hypothesis"))
    if not res.ok and p.decoy_ratio > 0:
        tested, decoy = _decoy_test(c, scored, last, p)
        if tested is not None:
            res = tested
        elif decoy is not None:   # searched, and B's mirror image fits A too well
            res.extra.update(decoy_score=decoy, decoy_tested_score=last.extra["score"])
            res.reason += "; decoy: B's mirror image scores %.0f vs %.0f" % (decoy, last.extra["score"])
    if fell_back:
        res.extra["fallback"] = True
    if res.ok and p.fine:
        r, t = _fine(c, *res.placement, res.extra["score"], p)
        res.x, res.y, th = matrix_to_pose(_grid_to_map(grid_a, grid_b, r, t))
        res.theta = wrap_angle(th)
    return done(res)


def check_placement(grid_a, grid_b, pose, params=None):
    """Judge a placement of grid_b's map frame in grid_a's map frame found elsewhere (a
    teammate's accepted alignment of this robot's map, inverted) on these two maps.

    The tests of :func:`align`'s validation that judge a placement on the overlap are applied
    as they stand: a proper rotation, the acceptance index, the wall match, the discounted
    evidence, the overlap, the matched walls, the conflicts and the degeneracy (no
    feature-rich waiver and no relief of the discounted evidence for feature support: a
    check that fails leaves the robot where it was, unplaced). The tests that judge a search
    (feature inliers, runner-ups, the mirror decoy) do not apply: nothing was searched here.

    Returns an :class:`AlignResult` of the placement as given (``inliers`` 0), ``ok`` with its
    evidence or with the reasons it fails.
    """
    p = params or AlignParams()
    t0 = time.perf_counter()
    x, y, th = (float(v) for v in pose)
    res = AlignResult(False, x, y, wrap_angle(th))

    def done(reason=""):
        res.ok, res.reason = not reason, reason
        res.ms = (time.perf_counter() - t0) * 1000.0
        return res

    if not all(math.isfinite(v) for v in (x, y, th)):
        return done("the placement is not finite")
    for name, g in (("A", grid_a), ("B", grid_b)):
        if g.width == 0 or g.height == 0:
            return done("map %s has no cells (%d x %d)" % (name, g.width, g.height))
    c = _Maps(grid_a, grid_b, p)
    if c.empty:
        return done("a map has (almost) no occupied cells")
    tg = np.linalg.inv(pose_to_matrix(*grid_a.origin)) @ pose_to_matrix(x, y, th) @ pose_to_matrix(*grid_b.origin)
    r, t = tg[:2, :2], tg[:2, 2]
    sc = _score(c.wa, c.wb, r, t, p)
    degeneracy = _degeneracy(c, r, t, sc["score"], p)[0]
    walls_m, overlap_m2 = sc["matched_walls"] * c.res_w, c.overlap_m2(sc)
    res.acceptance, res.wall_match, res.overlap_m2 = sc["acceptance"], sc["wall_match"], overlap_m2
    res.extra = {"score": sc["score"], "conflicts": sc["conflicts"], "matched_walls": sc["matched_walls"],
                 "degeneracy": degeneracy, "working_resolution": c.res_w,
                 "need_walls_m": c.need_walls, "need_overlap_m2": c.need_overlap, "checked": True}
    reasons = []
    if not is_proper_rotation(r):
        reasons.append("not a proper rotation")
    if sc["acceptance"] < p.min_acceptance:
        reasons.append("acceptance %.3f < %.3f" % (sc["acceptance"], p.min_acceptance))
    if sc["wall_match"] < p.min_wall_match:
        reasons.append("wall match %.3f < %.3f" % (sc["wall_match"], p.min_wall_match))
    if sc["score"] * c.res_w < p.min_score_m:
        reasons.append("discounted evidence %.1f m < %.1f" % (sc["score"] * c.res_w, p.min_score_m))
    if overlap_m2 < c.need_overlap:
        reasons.append("overlap %.1f m^2 < %.1f" % (overlap_m2, c.need_overlap))
    if walls_m < c.need_walls:
        reasons.append("matched walls %.1f m < %.1f" % (walls_m, c.need_walls))
    if sc["conflicts"] > p.max_conflict_ratio * max(sc["matched_walls"], 1.0):
        reasons.append("conflicts %d > %.2f x %.0f matched wall cells"
                       % (sc["conflicts"], p.max_conflict_ratio, sc["matched_walls"]))
    if degeneracy > p.max_degeneracy:
        reasons.append("degenerate: a shifted/turned placement keeps %.0f%% of the evidence" % (100 * degeneracy))
    return done("; ".join(reasons))


# --------------------------------------------------------------------------- consistency over time

@dataclass
class HistoryParams:
    """Parameters of :class:`TransformHistory`."""

    rotation_tolerance: float = math.radians(3.0)  # [rad] agreement with the accepted transform
    translation_tolerance: float = 0.3             # [m]
    confirm: int = 2                 # mutually agreeing candidates needed for the first acceptance
    beat_acceptance_margin: float = 0.02   # a disagreeing candidate must beat the accepted one's
    beat_inlier_factor: float = 1.5        # acceptance by this margin AND inliers by this factor
    window: int = 5                  # agreeing candidates averaged into the accepted transform


def _agree(a, b, hp):
    return (abs(wrap_angle(a[2] - b[2])) <= hp.rotation_tolerance
            and math.hypot(a[0] - b[0], a[1] - b[1]) <= hp.translation_tolerance)


def _mean_pose(results):
    w = np.array([max(r.inliers, 1) * max(r.acceptance, 1e-3) for r in results], float)
    x = float(np.dot(w, [r.x for r in results]) / w.sum())
    y = float(np.dot(w, [r.y for r in results]) / w.sum())
    th = math.atan2(float(np.dot(w, [math.sin(r.theta) for r in results])),
                    float(np.dot(w, [math.cos(r.theta) for r in results])))
    return x, y, th


class TransformHistory:
    """Accepted transforms of one teammate's map in the own map, over time.

    ``update(result)`` feeds one :class:`AlignResult` and returns the accepted
    transform (x, y, theta) or None while nothing is accepted yet. A candidate
    is accepted when it agrees with the accepted transform within the
    tolerances (the accepted transform becomes the evidence-weighted mean of
    the last ``window`` agreeing candidates, so it moves smoothly), or, when it
    disagrees, only if it clearly beats the accepted transform's evidence;
    then it replaces it. The first acceptance needs ``confirm`` mutually
    agreeing candidates (the seed's "last two transforms must agree").
    """

    def __init__(self, params=None):
        self.params = params or HistoryParams()
        self.members = []      # agreeing candidates behind the accepted transform
        self.pending = []      # candidates seen before the first acceptance
        self.accepted = None   # (x, y, theta)
        self.rejected = 0

    def _evidence(self):
        return (max(r.acceptance for r in self.members), max(r.inliers for r in self.members))

    def update(self, result):
        hp = self.params
        if result is None or not result.ok:
            return self.accepted
        cand = (result.x, result.y, result.theta)
        if self.accepted is None:
            self.pending.append(result)
            self.pending = self.pending[-max(hp.window, hp.confirm):]
            group = [r for r in self.pending if _agree((r.x, r.y, r.theta), cand, hp)]
            if len(group) >= hp.confirm:
                self.members = group[-hp.window:]
                self.accepted = _mean_pose(self.members)
                self.pending = []
            return self.accepted
        if _agree(self.accepted, cand, hp):
            self.members = (self.members + [result])[-hp.window:]
            self.accepted = _mean_pose(self.members)
            return self.accepted
        acc, inl = self._evidence()
        if result.acceptance >= acc + hp.beat_acceptance_margin and result.inliers >= hp.beat_inlier_factor * inl:
            self.members = [result]
            self.accepted = cand
        else:
            self.rejected += 1
        return self.accepted
