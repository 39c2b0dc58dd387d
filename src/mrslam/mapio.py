"""Occupancy grids and map_server's PGM + YAML files, without ROS.

The in-memory grid follows ``nav_msgs/OccupancyGrid``: ``data`` is an
``int8`` array of shape (height, width), row 0 at the origin (the bottom of
the picture), values -1 (unknown) or 0..100 (occupancy probability in %).
``origin`` is the pose (x [m], y [m], yaw [rad]) of cell (0, 0)'s corner in
the map frame, ``resolution`` is [m/cell].

PGM files are stored top row first, as map_server's ``map_saver`` writes
them: free 254, occupied 0, unknown 205, and are read with map_server's
trinary interpretation (``negate``, ``occupied_thresh``, ``free_thresh``).
"""

import math
import os
from dataclasses import dataclass, field

import numpy as np
import yaml

UNKNOWN = -1
FREE = 0
OCCUPIED = 100


class MapFormatError(ValueError):
    """A map file is missing, unreadable or inconsistent (message names it)."""


@dataclass
class Grid:
    """An occupancy grid in nav_msgs/OccupancyGrid conventions."""

    data: np.ndarray                      # int8 (height, width), -1 / 0..100
    resolution: float                     # [m/cell]
    origin: tuple = (0.0, 0.0, 0.0)       # (x [m], y [m], yaw [rad]) of cell (0,0)
    frame_id: str = "map"
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        self.data = np.asarray(self.data, dtype=np.int8)
        if self.data.ndim != 2:
            raise MapFormatError("grid data must be 2-D, got shape %s" % (self.data.shape,))
        if not (math.isfinite(self.resolution) and self.resolution > 0):
            raise MapFormatError("grid resolution must be > 0 m/cell, got %r" % self.resolution)
        self.origin = tuple(float(v) for v in self.origin)
        if len(self.origin) != 3 or not all(math.isfinite(v) for v in self.origin):
            raise MapFormatError("grid origin must be 3 finite numbers, got %r" % (self.origin,))

    @property
    def height(self):
        return self.data.shape[0]

    @property
    def width(self):
        return self.data.shape[1]

    def world_to_cell(self, x, y):
        """Map-frame metres -> (col, row) float cell coordinates (cell centres at .5)."""
        ox, oy, oyaw = self.origin
        dx, dy = np.asarray(x, float) - ox, np.asarray(y, float) - oy
        c, s = math.cos(-oyaw), math.sin(-oyaw)
        return (c * dx - s * dy) / self.resolution, (s * dx + c * dy) / self.resolution

    def cell_to_world(self, col, row):
        """(col, row) cell coordinates -> map-frame metres (use +0.5 for centres)."""
        ox, oy, oyaw = self.origin
        u, v = np.asarray(col, float) * self.resolution, np.asarray(row, float) * self.resolution
        c, s = math.cos(oyaw), math.sin(oyaw)
        return ox + c * u - s * v, oy + s * u + c * v

    def copy(self):
        return Grid(self.data.copy(), self.resolution, self.origin, self.frame_id, dict(self.meta))


def _read_pgm(path):
    """Read a binary (P5) or ASCII (P2) PGM; returns uint8/uint16 array, top row first."""
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except OSError as e:
        raise MapFormatError("cannot read map image %s: %s" % (path, e.strerror)) from e
    tokens, pos = [], 0
    while len(tokens) < 4:
        while pos < len(raw) and raw[pos:pos + 1].isspace():
            pos += 1
        if pos < len(raw) and raw[pos:pos + 1] == b"#":
            while pos < len(raw) and raw[pos:pos + 1] not in (b"\n", b"\r"):
                pos += 1
            continue
        start = pos
        while pos < len(raw) and not raw[pos:pos + 1].isspace() and raw[pos:pos + 1] != b"#":
            pos += 1
        if start == pos:
            raise MapFormatError("map image %s: truncated PGM header" % path)
        tokens.append(raw[start:pos])
    magic = tokens[0]
    try:
        width, height, maxval = int(tokens[1]), int(tokens[2]), int(tokens[3])
    except ValueError as e:
        raise MapFormatError("map image %s: bad PGM header %r" % (path, tokens)) from e
    if magic not in (b"P5", b"P2") or width <= 0 or height <= 0 or not 0 < maxval < 65536:
        raise MapFormatError("map image %s: not a PGM image (header %r)" % (path, tokens))
    if magic == b"P2":
        vals = np.array(raw[pos:].split(), dtype=np.int64)
        if vals.size < width * height:
            raise MapFormatError("map image %s: truncated pixel data" % path)
        return vals[:width * height].reshape(height, width), maxval
    pos += 1  # exactly one whitespace byte after maxval
    dtype = np.dtype(">u2") if maxval > 255 else np.dtype(np.uint8)
    need = width * height * dtype.itemsize
    if len(raw) - pos < need:
        raise MapFormatError("map image %s: truncated pixel data (%d of %d bytes)"
                             % (path, len(raw) - pos, need))
    return np.frombuffer(raw, dtype=dtype, count=width * height, offset=pos).reshape(height, width), maxval


def load_map(yaml_path):
    """Load a map_server PGM+YAML map into a Grid (trinary mode, like map_server).

    Raises:
        MapFormatError: the YAML or image is missing, unreadable or has bad fields.
    """
    try:
        with open(yaml_path) as f:
            meta = yaml.safe_load(f)
    except OSError as e:
        raise MapFormatError("cannot read map file %s: %s" % (yaml_path, e.strerror)) from e
    except yaml.YAMLError as e:
        raise MapFormatError("map file %s is not valid YAML: %s" % (yaml_path, e)) from e
    if not isinstance(meta, dict):
        raise MapFormatError("map file %s: expected a mapping with image/resolution/origin" % yaml_path)
    for key in ("image", "resolution", "origin"):
        if key not in meta:
            raise MapFormatError("map file %s: missing field '%s'" % (yaml_path, key))
    try:
        resolution = float(meta["resolution"])
        origin = [float(v) for v in meta["origin"]]
        negate = int(meta.get("negate", 0))
        occ_th = float(meta.get("occupied_thresh", 0.65))
        free_th = float(meta.get("free_thresh", 0.196))
    except (TypeError, ValueError) as e:
        raise MapFormatError("map file %s: bad numeric field: %s" % (yaml_path, e)) from e
    if len(origin) != 3:
        raise MapFormatError("map file %s: field 'origin' must be [x, y, yaw]" % yaml_path)
    if not (math.isfinite(resolution) and resolution > 0):
        raise MapFormatError("map file %s: field 'resolution' must be > 0" % yaml_path)
    image = os.path.join(os.path.dirname(os.path.abspath(yaml_path)), str(meta["image"]))
    if not os.path.isfile(image):
        raise MapFormatError("map file %s: field 'image': no such file %s" % (yaml_path, image))
    pix, maxval = _read_pgm(image)
    p = pix.astype(np.float64) / maxval
    occ = p if negate else 1.0 - p
    data = np.full(pix.shape, UNKNOWN, dtype=np.int8)
    data[occ > occ_th] = OCCUPIED
    data[occ < free_th] = FREE
    data = np.flipud(data).copy()  # image top row is the map's last row
    return Grid(data, resolution, tuple(origin), meta=meta)


def save_map(grid, yaml_path, occupied_thresh=0.65, free_thresh=0.196):
    """Write a Grid as map_server PGM+YAML (like map_saver: 0 occ, 254 free, 205 unknown).

    A cell counts as occupied at >= 65 %, free at <= 19.6 % (map_saver's
    thresholds), unknown otherwise. Returns the image path.
    """
    yaml_path = os.path.abspath(yaml_path)
    base = os.path.splitext(yaml_path)[0]
    pgm_path = base + ".pgm"
    d = grid.data
    img = np.full(d.shape, 205, dtype=np.uint8)
    img[(d >= 0) & (d <= 100 * free_thresh)] = 254
    img[d >= 100 * occupied_thresh] = 0
    img = np.flipud(img)
    os.makedirs(os.path.dirname(yaml_path) or ".", exist_ok=True)
    with open(pgm_path, "wb") as f:
        f.write(b"P5\n# CREATOR: mrslam %.3f m/pix\n%d %d\n255\n" % (grid.resolution, d.shape[1], d.shape[0]))
        f.write(np.ascontiguousarray(img).tobytes())
    meta = {
        "image": os.path.basename(pgm_path),
        "resolution": float(grid.resolution),
        "origin": [float(v) for v in grid.origin],
        "negate": 0,
        "occupied_thresh": occupied_thresh,
        "free_thresh": free_thresh,
    }
    with open(yaml_path, "w") as f:
        yaml.safe_dump(meta, f, default_flow_style=None, sort_keys=False)
    return pgm_path


def to_png_array(grid):
    """An 8-bit greyscale picture of the grid, top row first (rviz-like shades)."""
    d = grid.data.astype(np.int16)
    img = np.full(d.shape, 205, dtype=np.uint8)
    known = d >= 0
    img[known] = (254 - np.clip(d[known], 0, 100) * 254 // 100).astype(np.uint8)
    return np.flipud(img)
