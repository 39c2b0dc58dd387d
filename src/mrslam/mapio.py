"""Occupancy grids and map_server's image + YAML map files, without ROS.

The in-memory grid follows ``nav_msgs/OccupancyGrid``: ``data`` is an
``int8`` array of shape (height, width), row 0 at the origin (the bottom of
the picture), values -1 (unknown) or 0..100 (occupancy probability in %).
``origin`` is the pose (x [m], y [m], yaw [rad]) of cell (0, 0)'s corner in
the map frame, ``resolution`` is [m/cell].

Map images are stored top row first. :func:`load_map` reads what map_server
reads: PGM (P5 and P2) with its own reader, PNG, BMP, JPEG, TIFF, PPM and the
other formats OpenCV decodes through cv2 (imported only then, so that this
module, which every ROS node imports, needs only numpy and yaml). Colour
pixels are averaged to grey, and the YAML's ``mode`` is interpreted as
map_server does (see :func:`load_map`). :func:`save_map` writes a PGM like
``map_saver`` (free 254, occupied 0, unknown 205, ``mode: trinary``) or,
with ``mode="raw"``, the cell values themselves.
"""

import math
import os
from dataclasses import dataclass, field

import numpy as np
import yaml

UNKNOWN = -1
FREE = 0
OCCUPIED = 100
OCCUPIED_THRESH = 0.65      # map_server's (and map_saver's) default thresholds, as fractions
FREE_THRESH = 0.196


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


MODES = ("trinary", "scale", "raw")   # map_server's interpretations of the image (YAML ``mode``)
MAX_YAML_BYTES = 1 << 20              # a map YAML is a few lines; anything larger is not one


def _image_kind(head):
    """The image format whose signature starts the bytes ``head``, or None."""
    if len(head) >= 3 and head[:1] == b"P" and head[1:2] in (b"1", b"2", b"3", b"4", b"5", b"6") \
            and head[2:3].isspace():
        return "PGM" if head[1:2] in (b"2", b"5") else "PNM"
    for magic, kind in ((b"\x89PNG", "PNG"), (b"\xff\xd8\xff", "JPEG"), (b"BM", "BMP"), (b"GIF8", "GIF"),
                        (b"II*\x00", "TIFF"), (b"MM\x00*", "TIFF")):
        if head.startswith(magic):
            return kind
    return None


def _parse_pgm(path, raw):
    """Pixels of a binary (P5) or ASCII (P2) PGM held in ``raw``: (array, maxval), top row first."""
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
        try:
            vals = np.array(raw[pos:].split(), dtype=np.int64)
        except ValueError as e:
            raise MapFormatError("map image %s: bad ASCII PGM pixel data" % path) from e
        if vals.size < width * height:
            raise MapFormatError("map image %s: truncated pixel data" % path)
        return np.clip(vals[:width * height], 0, maxval).reshape(height, width), maxval
    pos += 1  # exactly one whitespace byte after maxval
    dtype = np.dtype(">u2") if maxval > 255 else np.dtype(np.uint8)
    need = width * height * dtype.itemsize
    if len(raw) - pos < need:
        raise MapFormatError("map image %s: truncated pixel data (%d of %d bytes)"
                             % (path, len(raw) - pos, need))
    pix = np.frombuffer(raw, dtype=dtype, count=width * height, offset=pos).reshape(height, width)
    return np.minimum(pix, maxval), maxval


def _read_image(path):
    """(grey, alpha) of a map image, top row first.

    ``grey`` is float64 in [0, 255]: the mean of the colour channels (alpha excluded), scaled to 8
    bits; ``alpha`` is None (no alpha channel) or a bool array, False where the pixel is fully
    transparent (alpha 0).
    PGM P5/P2 are read here; every other format through OpenCV (imported here, not at module level).
    """
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except OSError as e:
        raise MapFormatError("cannot read map image %s: %s" % (path, e.strerror)) from e
    if raw[:2] in (b"P5", b"P2"):
        pix, maxval = _parse_pgm(path, raw)
        return pix.astype(np.float64) * (255.0 / maxval), None
    try:
        import cv2  # lazily: only non-PGM images need it
    except ImportError as e:
        raise MapFormatError("map image %s is not a PGM; reading %s images needs OpenCV (python3-opencv)"
                             % (path, _image_kind(raw[:8]) or "other")) from e
    img = cv2.imdecode(np.frombuffer(raw, np.uint8), cv2.IMREAD_UNCHANGED) if raw else None
    if img is None:
        raise MapFormatError("map image %s: not an image format map_server or OpenCV can read "
                             "(PGM, PNG, BMP, JPEG, TIFF, ...)" % path)
    if img.dtype == np.uint8:
        scale = 1.0
    elif img.dtype == np.uint16:
        scale = 255.0 / 65535.0
    else:
        raise MapFormatError("map image %s: %s pixels are not supported (8 or 16 bit integer expected)"
                             % (path, img.dtype))
    if img.ndim == 2:
        return img.astype(np.float64) * scale, None
    channels = img.shape[2]
    if channels in (2, 4):       # grey + alpha, BGR + alpha: alpha is the last channel
        colour, alpha = img[:, :, :channels - 1], img[:, :, channels - 1]
        opaque = alpha > 0       # map_server: alpha < 1.0 of 0..255, i.e. fully transparent
    else:
        colour, opaque = img, None
    return colour.astype(np.float64).mean(axis=2) * scale, opaque


def _read_yaml(yaml_path):
    """The mapping of a map YAML; clear errors for an image, a binary or a non-mapping file."""
    try:
        with open(yaml_path, "rb") as f:
            raw = f.read(MAX_YAML_BYTES + 1)
    except OSError as e:
        raise MapFormatError("cannot read map file %s: %s" % (yaml_path, e.strerror)) from e
    expected = "expected a map_server YAML (image:, resolution:, origin:, ...)"
    kind = _image_kind(raw[:8])
    if kind is not None:
        raise MapFormatError("map file %s is not a map YAML (it is a %s image); %s, such as the .yaml "
                             "that names this image" % (yaml_path, kind, expected))
    if len(raw) > MAX_YAML_BYTES:
        raise MapFormatError("map file %s is not a map YAML (more than %d bytes); %s"
                             % (yaml_path, MAX_YAML_BYTES, expected))
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise MapFormatError("map file %s is not a map YAML (binary data); %s" % (yaml_path, expected)) from e
    if "\x00" in text:
        raise MapFormatError("map file %s is not a map YAML (binary data); %s" % (yaml_path, expected))
    try:
        meta = yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = " at line %d, column %d" % (mark.line + 1, mark.column + 1) if mark is not None else ""
        problem = getattr(e, "problem", None) or (str(e).splitlines() or ["?"])[0]
        raise MapFormatError("map file %s is not valid YAML (%s%s); %s"
                             % (yaml_path, problem, where, expected)) from e
    if not isinstance(meta, dict):
        raise MapFormatError("map file %s is not a map YAML (no key: value mapping); %s" % (yaml_path, expected))
    return meta


def occupancy_from_image(grey, alpha, mode="trinary", negate=0, occupied_thresh=OCCUPIED_THRESH, free_thresh=FREE_THRESH):
    """map_server's interpretation of a map image (top row first) as OccupancyGrid values, top row first.

    ``grey`` is the 0..255 grey level (colour channels averaged), ``alpha`` None or False where
    fully transparent.
    With ``negate`` the grey level is inverted first (255 - grey). Then p = (255 - grey) / 255:

    * trinary (default): p > occupied_thresh -> 100, p < free_thresh -> 0, else -1 (alpha ignored:
      ROS 1's image_loader averages an alpha channel into the grey level in this mode, which
      turns an opaque unknown 205 into free; here alpha never changes the grey level);
    * scale: p > occupied_thresh -> 100, p < free_thresh -> 0, else -1 if the pixel is fully
      transparent, else 1 + 98 * (p - free) / (occupied - free), truncated (1..99), in that
      order, as map_server's image_loader does;
    * raw: the grey level itself is the value: 0..100 as is, anything above (255 as map_server's
      int8 cast gives -1, and the out-of-range 101..254) -> -1 (unknown).
    """
    if mode not in MODES:
        raise ValueError("mode must be one of %s, got %r" % ("/".join(MODES), mode))
    g = np.asarray(grey, np.float64)
    if negate:
        g = 255.0 - g
    data = np.full(g.shape, UNKNOWN, dtype=np.int8)
    if mode == "raw":
        v = np.floor(g + 1e-9)
        ok = (v >= 0) & (v <= 100)
        data[ok] = v[ok].astype(np.int8)
        return data
    occ = (255.0 - g) / 255.0
    if mode == "scale":
        span = occupied_thresh - free_thresh
        ratio = (occ - free_thresh) / span if span > 0 else np.zeros_like(occ)
        data[:] = np.clip(np.trunc(1.0 + 98.0 * ratio), 1, 99).astype(np.int8)
        if alpha is not None:
            data[~np.asarray(alpha, bool)] = UNKNOWN
    data[occ > occupied_thresh] = OCCUPIED
    data[occ < free_thresh] = FREE
    return data


def load_map(yaml_path):
    """Load a map_server map (YAML + PGM/PNG/... image) into a Grid, as map_server does.

    The YAML's ``mode`` (trinary, the default; scale; raw), ``negate``, ``occupied_thresh`` (0.65)
    and ``free_thresh`` (0.196) are applied as in :func:`occupancy_from_image`.

    Raises:
        MapFormatError: the YAML or image is missing, unreadable, not a map or has bad fields.
    """
    meta = _read_yaml(yaml_path)
    for key in ("image", "resolution", "origin"):
        if key not in meta:
            raise MapFormatError("map file %s: missing field '%s'" % (yaml_path, key))
    try:
        resolution = float(meta["resolution"])
        origin = [float(v) for v in meta["origin"]]
        negate = int(meta.get("negate", 0))
        occ_th = float(meta.get("occupied_thresh", OCCUPIED_THRESH))
        free_th = float(meta.get("free_thresh", FREE_THRESH))
    except (TypeError, ValueError) as e:
        raise MapFormatError("map file %s: bad numeric field: %s" % (yaml_path, e)) from e
    if len(origin) != 3:
        raise MapFormatError("map file %s: field 'origin' must be [x, y, yaw]" % yaml_path)
    check_resolution(resolution, "map file %s: field 'resolution'" % yaml_path)
    _check_thresholds(occ_th, free_th, "map file %s: fields 'occupied_thresh' and 'free_thresh'" % yaml_path)
    mode = meta.get("mode", "trinary")
    if mode not in MODES:
        raise MapFormatError("map file %s: field 'mode' must be trinary, scale or raw, got %r" % (yaml_path, mode))
    image = map_image_path(yaml_path, meta)
    if not os.path.isfile(image):
        raise MapFormatError("map file %s: field 'image': no such file %s" % (yaml_path, image))
    return _grid_from_image(image, resolution, origin, mode, negate, occ_th, free_th, meta)


def check_cell_values(data, what):
    """Raises MapFormatError unless every cell is -1 (unknown) or 0..100, as nav_msgs/OccupancyGrid
    defines them (``what`` names the map in the message)."""
    if data.size == 0:
        return
    lo, hi = int(data.min()), int(data.max())
    if lo < -1 or hi > 100:
        raise MapFormatError("%s cell values must be -1 (unknown) or 0..100, got %d..%d" % (what, lo, hi))


def saved_image_path(yaml_path):
    """The absolute path of the PGM that :func:`save_map` writes beside ``yaml_path``."""
    return os.path.splitext(os.path.abspath(yaml_path))[0] + ".pgm"


def map_image_path(yaml_path, meta):
    """The absolute path of the image a map YAML's mapping ``meta`` names (relative to the YAML)."""
    return os.path.join(os.path.dirname(os.path.abspath(yaml_path)), str(meta["image"]))


def load_image_map(image_path, resolution, negate=0, occupied_thresh=OCCUPIED_THRESH, free_thresh=FREE_THRESH):
    """Load a bare map image at ``resolution`` m/cell: map_server's deprecated ``IMAGE RESOLUTION``.

    As map_server does for that form: origin (0, 0, 0), trinary mode; ``negate`` and the
    thresholds are map_server's private parameters of that form (defaults 0, 0.65, 0.196).
    Stricter than map_server, which reads the resolution with atof: "0.05m" or "abc" is an
    error here, not 0.05 or 0.

    Raises:
        MapFormatError: the resolution is not a positive number, a threshold is not finite, or
        the image is unreadable.
    """
    try:
        resolution = float(resolution)
    except (TypeError, ValueError) as e:
        raise MapFormatError("map resolution %r is not a number" % (resolution,)) from e
    check_resolution(resolution, "map resolution")
    try:
        negate, occupied_thresh, free_thresh = int(negate), float(occupied_thresh), float(free_thresh)
    except (TypeError, ValueError) as e:
        raise MapFormatError("map image %s: bad negate or threshold: %s" % (image_path, e)) from e
    _check_thresholds(occupied_thresh, free_thresh, "map image %s: occupied_thresh and free_thresh" % image_path)
    meta = {"image": os.path.basename(image_path), "resolution": resolution,
            "origin": [0.0, 0.0, 0.0], "negate": negate, "occupied_thresh": occupied_thresh,
            "free_thresh": free_thresh, "mode": "trinary"}
    return _grid_from_image(image_path, resolution, meta["origin"], "trinary", negate,
                            occupied_thresh, free_thresh, meta)


def check_resolution(resolution, what):
    """A resolution must be > 0 and stay a positive finite number as MapMetaData's float32."""
    if not (math.isfinite(resolution) and resolution > 0):
        raise MapFormatError("%s must be > 0 m/cell, got %r" % (what, resolution))
    with np.errstate(over="ignore"):
        as_float32 = float(np.float32(resolution))
    if not (math.isfinite(as_float32) and as_float32 > 0):
        raise MapFormatError("%s %r m/cell does not fit nav_msgs/MapMetaData's float32" % (what, resolution))


def _check_thresholds(occ_th, free_th, what):
    """The occupied and free thresholds must be finite numbers."""
    if not (math.isfinite(occ_th) and math.isfinite(free_th)):
        raise MapFormatError("%s must be finite" % what)


def _grid_from_image(image, resolution, origin, mode, negate, occ_th, free_th, meta):
    grey, alpha = _read_image(image)
    data = occupancy_from_image(grey, alpha, mode, negate, occ_th, free_th)
    data = np.flipud(data).copy()  # image top row is the map's last row
    return Grid(data, resolution, tuple(origin), meta=meta)


def _short_resolution(res):
    """The resolution as written: a value that came through nav_msgs/MapMetaData's float32
    (0.05000000074505806) is written as the shortest decimal that is the same float32 (0.05)."""
    res = float(res)
    r32 = np.float32(res)
    return float(str(r32)) if float(r32) == res else res


def save_map(grid, yaml_path, occupied_thresh=OCCUPIED_THRESH, free_thresh=FREE_THRESH, mode="trinary",
             free_max=None, occupied_min=None):
    """Write a Grid as a map_server PGM + YAML; returns the image path.

    ``mode="trinary"`` (default) writes 0 (occupied) for cells >= ``occupied_min`` %, 254 (free)
    for cells 0..``free_max`` %, 205 (unknown) for the rest, and ``mode: trinary``. The two
    default to the YAML's thresholds (>= 65 %, <= 19.6 %); map_saver's ``--occ`` / ``--free``
    set them apart from the YAML, which keeps 0.65 / 0.196 so that the three shades read back
    as occupied, free and unknown. ``mode="raw"`` keeps every value: the pixel is the cell's
    value 0..100, 255 for unknown, and the YAML says ``mode: raw`` (map_server and
    :func:`load_map` read it back unchanged).

    The image is ``yaml_path`` with its extension replaced by ``.pgm`` (:func:`saved_image_path`).

    Raises:
        ValueError: a bad mode or thresholds, or a ``yaml_path`` ending in ``.pgm`` (it would
            be its own image).
        OSError: the files cannot be written.
    """
    if mode not in ("trinary", "raw"):
        raise ValueError("save_map: mode must be 'trinary' or 'raw', got %r" % (mode,))
    free_max = 100 * free_thresh if free_max is None else free_max
    occupied_min = 100 * occupied_thresh if occupied_min is None else occupied_min
    if not (0 <= free_max < occupied_min <= 100):
        raise ValueError("save_map: need 0 <= free %% (%r) < occupied %% (%r) <= 100"
                         % (free_max, occupied_min))
    yaml_path = os.path.abspath(yaml_path)
    pgm_path = saved_image_path(yaml_path)
    if pgm_path == yaml_path:
        raise ValueError("save_map: %s would be both the YAML and its image; name the YAML "
                         "(e.g. %s.yaml), the PGM is written beside it"
                         % (yaml_path, os.path.splitext(yaml_path)[0]))
    d = grid.data
    if mode == "raw":
        img = np.flipud(np.where(d >= 0, np.clip(d, 0, 100), 255).astype(np.uint8))
    else:
        img = to_trinary_array(grid, free_max, occupied_min)
    os.makedirs(os.path.dirname(yaml_path) or ".", exist_ok=True)
    with open(pgm_path, "wb") as f:
        f.write(b"P5\n# CREATOR: mrslam %.3f m/pix\n%d %d\n255\n" % (grid.resolution, d.shape[1], d.shape[0]))
        f.write(np.ascontiguousarray(img).tobytes())
    meta = {
        "image": os.path.basename(pgm_path),
        "mode": mode,
        "resolution": _short_resolution(grid.resolution),
        "origin": [round(float(v), 9) + 0.0 for v in grid.origin],   # no float noise (-0.9999999999999993)
        "negate": 0,
        "occupied_thresh": occupied_thresh,
        "free_thresh": free_thresh,
    }
    with open(yaml_path, "w") as f:
        yaml.safe_dump(meta, f, default_flow_style=None, sort_keys=False)
    return pgm_path


def to_trinary_array(grid, free_max=100 * FREE_THRESH, occupied_min=100 * OCCUPIED_THRESH):
    """The grid as the trinary PGM of :func:`save_map` shows it, top row first: 0 (occupied) for
    cells >= ``occupied_min`` %, 254 (free) for 0..``free_max`` %, 205 (unknown) for the rest."""
    d = grid.data
    img = np.full(d.shape, 205, dtype=np.uint8)
    img[(d >= 0) & (d <= free_max)] = 254
    img[d >= occupied_min] = 0
    return np.flipud(img)


def to_png_array(grid):
    """An 8-bit greyscale picture of the grid, top row first (rviz-like shades of the occupancy
    value; unknown 205). :func:`to_trinary_array` shows it as its saved PGM does."""
    d = grid.data.astype(np.int16)
    img = np.full(d.shape, 205, dtype=np.uint8)
    known = d >= 0
    img[known] = (254 - np.clip(d[known], 0, 100) * 254 // 100).astype(np.uint8)
    return np.flipud(img)
