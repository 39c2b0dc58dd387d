"""map_server PGM+YAML round trips and bad-input errors for mrslam.mapio."""
import os
import subprocess
import sys

import numpy as np
import pytest
import yaml

from mrslam import mapio

SHARED = os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared")


def _grid():
    data = np.full((30, 40), -1, dtype=np.int8)
    data[5:25, 5:35] = 0
    data[5, 5:35] = 100
    data[10:12, 20] = 100
    return mapio.Grid(data, 0.05, (-1.0, 2.0, 0.0))


def test_round_trip_keeps_cells_resolution_origin(tmp_path):
    g = _grid()
    mapio.save_map(g, str(tmp_path / "m.yaml"))
    back = mapio.load_map(str(tmp_path / "m.yaml"))
    assert back.resolution == pytest.approx(0.05)
    assert back.origin == pytest.approx(g.origin)
    np.testing.assert_array_equal(back.data, g.data)


def test_row_zero_is_the_bottom_of_the_image(tmp_path):
    g = _grid()
    pgm = mapio.save_map(g, str(tmp_path / "m.yaml"))
    raw = open(pgm, "rb").read()
    pix = np.frombuffer(raw[-g.width * g.height:], np.uint8).reshape(g.height, g.width)
    # grid row 5 (occupied wall) is image row height-1-5
    assert (pix[g.height - 1 - 5, 5:35] == 0).all()
    assert (pix[0] == 205).all()


def test_cell_world_conversions_are_inverse():
    g = mapio.Grid(np.zeros((10, 10), np.int8), 0.1, (1.0, -2.0, 0.3))
    x, y = g.cell_to_world(3.5, 7.25)
    c, r = g.world_to_cell(x, y)
    assert (c, r) == pytest.approx((3.5, 7.25))


def test_reads_real_map_server_file():
    path = os.path.join(SHARED, "data", "map-merging-mapstitch-data", "tiz_01", "map.yaml")
    if not os.path.exists(path):
        pytest.skip("shared data not present")
    g = mapio.load_map(path)
    assert g.data.shape == (1024, 1024)
    assert g.resolution == pytest.approx(0.05)
    assert (g.data == 100).any() and (g.data == 0).any() and (g.data == -1).any()


def test_missing_image_names_the_field(tmp_path):
    (tmp_path / "m.yaml").write_text("image: nothere.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    with pytest.raises(mapio.MapFormatError, match="image"):
        mapio.load_map(str(tmp_path / "m.yaml"))


@pytest.mark.parametrize("text, field", [
    ("image: a.pgm\norigin: [0, 0, 0]\n", "resolution"),
    ("image: a.pgm\nresolution: -1\norigin: [0, 0, 0]\n", "resolution"),
    ("image: a.pgm\nresolution: 0.05\norigin: [0, 0]\n", "origin"),
    ("[1, 2", "YAML"),
])
def test_bad_yaml_fields(tmp_path, text, field):
    (tmp_path / "m.yaml").write_text(text)
    with pytest.raises(mapio.MapFormatError, match=field):
        mapio.load_map(str(tmp_path / "m.yaml"))


def test_truncated_pgm(tmp_path):
    (tmp_path / "a.pgm").write_bytes(b"P5\n10 10\n255\n" + bytes(20))
    (tmp_path / "m.yaml").write_text("image: a.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    with pytest.raises(mapio.MapFormatError, match="truncated"):
        mapio.load_map(str(tmp_path / "m.yaml"))


# --- not a YAML, image formats, map_server modes -------------------------------------------------

def _yaml(tmp_path, image, extra="", name="m.yaml"):
    (tmp_path / name).write_text("image: %s\nresolution: 0.05\norigin: [-1.0, 2.0, 0.0]\nnegate: 0\n"
                                 "occupied_thresh: 0.65\nfree_thresh: 0.196\n%s" % (image, extra))
    return str(tmp_path / name)


def test_an_image_given_as_the_yaml_is_a_clear_error(tmp_path):
    pgm = mapio.save_map(_grid(), str(tmp_path / "m.yaml"))
    with pytest.raises(mapio.MapFormatError, match=r"is not a map YAML \(it is a PGM image\).*map_server YAML"):
        mapio.load_map(pgm)
    (tmp_path / "x.png").write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(256)))
    with pytest.raises(mapio.MapFormatError, match=r"not a map YAML \(it is a PNG image\)"):
        mapio.load_map(str(tmp_path / "x.png"))
    (tmp_path / "bin").write_bytes(b"\x00\x01\xfe\xff" * 100)
    with pytest.raises(mapio.MapFormatError, match=r"not a map YAML \(binary data\).*map_server YAML"):
        mapio.load_map(str(tmp_path / "bin"))
    (tmp_path / "list.yaml").write_text("- a\n- b\n")
    with pytest.raises(mapio.MapFormatError, match="not a map YAML"):
        mapio.load_map(str(tmp_path / "list.yaml"))
    (tmp_path / "bad.yaml").write_text("a: `b\n")
    with pytest.raises(mapio.MapFormatError, match="line 1") as e:
        mapio.load_map(str(tmp_path / "bad.yaml"))
    assert "\n" not in str(e.value)


def test_png_bmp_and_colour_images_read_like_the_pgm(tmp_path):
    cv2 = pytest.importorskip("cv2")
    g = _grid()
    pgm = mapio.save_map(g, str(tmp_path / "m.yaml"))
    grey = cv2.imread(pgm, cv2.IMREAD_UNCHANGED)
    assert grey.shape == (g.height, g.width)
    cv2.imwrite(str(tmp_path / "grey.png"), grey)
    cv2.imwrite(str(tmp_path / "grey.bmp"), grey)
    cv2.imwrite(str(tmp_path / "rgb.png"), cv2.merge([grey, grey, grey]))
    # colour channels are averaged to grey (here B, G, R differ by one level: same mean)
    cv2.imwrite(str(tmp_path / "tinted.png"), cv2.merge([grey, np.clip(grey.astype(int) + 1, 0, 255).astype(np.uint8),
                                                         np.clip(grey.astype(int) - 1, 0, 255).astype(np.uint8)]))
    cv2.imwrite(str(tmp_path / "grey16.png"), grey.astype(np.uint16) * 257)
    for name in ("grey.png", "grey.bmp", "rgb.png", "tinted.png", "grey16.png"):
        back = mapio.load_map(_yaml(tmp_path, name, name=name + ".yaml"))
        np.testing.assert_array_equal(back.data, g.data, err_msg=name)
        assert back.origin == pytest.approx((-1.0, 2.0, 0.0))


def test_real_map_as_png_reads_like_its_pgm(tmp_path):
    cv2 = pytest.importorskip("cv2")
    path = os.path.join(SHARED, "data", "map-merging-mapstitch-data", "tiz_01", "map.yaml")
    if not os.path.exists(path):
        pytest.skip("shared data not present")
    ref = mapio.load_map(path)
    cv2.imwrite(str(tmp_path / "map.png"), cv2.imread(os.path.join(os.path.dirname(path), "map.pgm"),
                                                      cv2.IMREAD_UNCHANGED))
    back = mapio.load_map(_yaml(tmp_path, "map.png"))
    np.testing.assert_array_equal(back.data, ref.data)


def test_ascii_and_16_bit_pgm(tmp_path):
    # 2x3, top row first: occupied, unknown, free / free, free, occupied
    (tmp_path / "a.pgm").write_bytes(b"P2\n# comment\n3 2\n255\n0 205 254\n254 254 0\n")
    (tmp_path / "b.pgm").write_bytes(b"P5\n3 2\n65535\n" + np.array([0, 205 * 257, 65535, 65535, 65535, 0],
                                                                    ">u2").tobytes())
    want = [[0, 0, 100], [100, -1, 0]]   # row 0 = the bottom image row
    for name in ("a.pgm", "b.pgm"):
        assert mapio.load_map(_yaml(tmp_path, name, name=name + ".yaml")).data.tolist() == want, name


def test_negate_swaps_black_and_white(tmp_path):
    (tmp_path / "a.pgm").write_bytes(b"P2\n4 1\n255\n0 128 205 255\n")
    assert mapio.load_map(_yaml(tmp_path, "a.pgm")).data.tolist() == [[100, -1, -1, 0]]
    (tmp_path / "n.yaml").write_text("image: a.pgm\nresolution: 1\norigin: [0, 0, 0]\nnegate: 1\n")
    assert mapio.load_map(str(tmp_path / "n.yaml")).data.tolist() == [[0, -1, 100, 100]]  # 255 - 205: p 0.8


def test_mode_scale_maps_grey_levels_between_the_thresholds_and_alpha_to_unknown(tmp_path):
    cv2 = pytest.importorskip("cv2")
    # grey levels: p = (255 - x) / 255; free_thresh 0.196 (x > 205.0), occupied_thresh 0.65 (x < 89.25)
    x = np.array([[255, 210, 205, 150, 90, 89, 0, 150, 150, 0, 255]], np.uint8)
    # map_server's image_loader: the thresholds first, then a fully transparent (alpha 0)
    # in-between pixel is unknown; a half-transparent one is a value like an opaque one
    alpha = np.array([[255, 255, 255, 255, 255, 255, 255, 0, 128, 0, 0]], np.uint8)
    cv2.imwrite(str(tmp_path / "s.png"), cv2.merge([x, x, x, alpha]))
    got = mapio.load_map(_yaml(tmp_path, "s.png", "mode: scale\n")).data[0].tolist()
    p = (255 - x[0].astype(float)) / 255
    mid = lambda v: int(1 + 98 * (v - 0.196) / (0.65 - 0.196))   # map_server's image_loader
    assert got == [0, 0, mid(p[2]), mid(p[3]), mid(p[4]), 100, 100, -1, mid(p[8]), 100, 0]
    assert 1 <= got[2] < got[3] < got[4] <= 99
    # the same image in trinary (the default): in-between is unknown, alpha is not used
    got = mapio.load_map(_yaml(tmp_path, "s.png", name="t.yaml")).data[0].tolist()
    assert got == [0, 0, -1, -1, -1, 100, 100, -1, -1, 100, 0]
    got = mapio.load_map(_yaml(tmp_path, "s.png", "mode: trinary\n", name="t2.yaml")).data[0].tolist()
    assert got == [0, 0, -1, -1, -1, 100, 100, -1, -1, 100, 0]


def test_mode_raw_takes_the_pixel_as_the_value(tmp_path):
    (tmp_path / "r.pgm").write_bytes(b"P2\n6 1\n255\n0 1 50 100 101 255\n")
    got = mapio.load_map(_yaml(tmp_path, "r.pgm", "mode: raw\n")).data[0].tolist()
    assert got == [0, 1, 50, 100, -1, -1]


def test_bad_mode_names_the_field(tmp_path):
    (tmp_path / "r.pgm").write_bytes(b"P2\n1 1\n255\n0\n")
    with pytest.raises(mapio.MapFormatError, match="'mode'.*trinary, scale or raw"):
        mapio.load_map(_yaml(tmp_path, "r.pgm", "mode: Scaled\n"))


def test_save_writes_its_mode_and_raw_keeps_every_value(tmp_path):
    g = _grid()
    g.data[6, 6:10] = [1, 37, 64, 99]
    mapio.save_map(g, str(tmp_path / "t.yaml"))
    assert yaml.safe_load((tmp_path / "t.yaml").read_text())["mode"] == "trinary"
    back = mapio.load_map(str(tmp_path / "t.yaml"))
    assert back.data[6, 6:10].tolist() == [0, -1, -1, 100]     # trinary: map_saver's thresholds
    mapio.save_map(g, str(tmp_path / "r.yaml"), mode="raw")
    assert yaml.safe_load((tmp_path / "r.yaml").read_text())["mode"] == "raw"
    back = mapio.load_map(str(tmp_path / "r.yaml"))
    np.testing.assert_array_equal(back.data, g.data)
    assert back.origin == pytest.approx(g.origin)
    with pytest.raises(ValueError, match="mode"):
        mapio.save_map(g, str(tmp_path / "s.yaml"), mode="scale")


def test_save_thresholds_apart_from_the_yaml(tmp_path):
    """map_saver's --free / --occ: where cells are cut, while the YAML keeps 0.65 / 0.196 so
    that the three shades read back as free, occupied and unknown."""
    g = _grid()
    vals = [-1, 0, 10, 19, 20, 25, 26, 50, 64, 65, 99, 100]
    g.data[6, 6:6 + len(vals)] = vals
    mapio.save_map(g, str(tmp_path / "c.yaml"), free_max=25, occupied_min=65)
    meta = yaml.safe_load((tmp_path / "c.yaml").read_text())
    assert (meta["free_thresh"], meta["occupied_thresh"]) == (0.196, 0.65)
    back = mapio.load_map(str(tmp_path / "c.yaml"))
    assert back.data[6, 6:6 + len(vals)].tolist() == [-1, 0, 0, 0, 0, 0, -1, -1, -1, 100, 100, 100]
    mapio.save_map(g, str(tmp_path / "d.yaml"), free_max=5, occupied_min=50)
    back = mapio.load_map(str(tmp_path / "d.yaml"))
    assert back.data[6, 6:6 + len(vals)].tolist() == [-1, 0, -1, -1, -1, -1, -1, 100, 100, 100, 100, 100]
    for free_max, occupied_min in ((65, 65), (70, 65), (-1, 65), (25, 101)):
        with pytest.raises(ValueError, match="free"):
            mapio.save_map(g, str(tmp_path / "e.yaml"), free_max=free_max, occupied_min=occupied_min)


def test_a_float32_resolution_is_written_short(tmp_path):
    """nav_msgs/MapMetaData carries the resolution as float32: 0.05 arrives as 0.0500000007..."""
    g = _grid()
    g.resolution = float(np.float32(0.05))
    mapio.save_map(g, str(tmp_path / "f.yaml"))
    assert "resolution: 0.05\n" in (tmp_path / "f.yaml").read_text()
    g.resolution = 0.0123456789012345          # a float64 resolution is kept whole
    mapio.save_map(g, str(tmp_path / "g.yaml"))
    assert yaml.safe_load((tmp_path / "g.yaml").read_text())["resolution"] == 0.0123456789012345


def test_mapio_needs_no_cv2_for_pgm_maps(tmp_path):
    """ROS nodes import mapio (through rosconv): it must import, and read PGM maps, without OpenCV."""
    mapio.save_map(_grid(), str(tmp_path / "m.yaml"))
    (tmp_path / "x.png").write_bytes(b"\x89PNG\r\n\x1a\n")
    _yaml(tmp_path, "x.png", name="p.yaml")
    code = ("import sys; sys.modules['cv2'] = None\n"
            "from mrslam import mapio\n"
            "assert mapio.load_map(%r).data.shape == (30, 40)\n"
            "try:\n    mapio.load_map(%r)\nexcept mapio.MapFormatError as e:\n    print(e)\n"
            "assert sys.modules['cv2'] is None\n" % (str(tmp_path / "m.yaml"), str(tmp_path / "p.yaml")))
    env = dict(os.environ, PYTHONPATH=os.path.join(os.path.dirname(__file__), "..", "..", "src"))
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=60)
    assert p.returncode == 0, p.stderr
    assert "OpenCV" in p.stdout and "PNG" in p.stdout


def test_image_with_a_resolution_loads_as_map_server_s_deprecated_form(tmp_path):
    g = _grid()
    pgm = mapio.save_map(g, str(tmp_path / "m.yaml"))
    back = mapio.load_image_map(pgm, "0.1")
    np.testing.assert_array_equal(back.data, g.data)
    assert back.resolution == pytest.approx(0.1)
    assert back.origin == (0.0, 0.0, 0.0)            # the form has no origin: map_server's zero


@pytest.mark.parametrize("res", ["0", "-0.05", "nan", "inf", "fast", None])
def test_image_map_with_a_bad_resolution_says_so(tmp_path, res):
    pgm = mapio.save_map(_grid(), str(tmp_path / "m.yaml"))
    with pytest.raises(mapio.MapFormatError, match="resolution"):
        mapio.load_image_map(pgm, res)


def test_image_map_takes_negate_and_thresholds(tmp_path):
    g = _grid()
    pgm = mapio.save_map(g, str(tmp_path / "m.yaml"))
    neg = mapio.load_image_map(pgm, 0.05, negate=1)
    # negated, p = value / 255: the black walls (0) read free, free space (254) and unknown
    # (205, p = 0.80) occupied
    want = np.where(g.data == 100, 0, 100).astype(np.int8)
    np.testing.assert_array_equal(neg.data, want)
    # 205 is p = 0.196 occupied: with free_thresh 0.2 it reads free
    loose = mapio.load_image_map(pgm, 0.05, free_thresh=0.2)
    np.testing.assert_array_equal(loose.data, np.where(g.data == -1, 0, g.data))
    with pytest.raises(mapio.MapFormatError, match="finite"):
        mapio.load_image_map(pgm, 0.05, occupied_thresh=float("nan"))


@pytest.mark.parametrize("res", ["1e-300", "1e39"])
def test_a_resolution_beyond_float32_is_refused_by_both_forms(tmp_path, res):
    pgm = mapio.save_map(_grid(), str(tmp_path / "m.yaml"))
    with pytest.raises(mapio.MapFormatError, match="float32"):
        mapio.load_image_map(pgm, res)
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: %s\norigin: [0, 0, 0]\n" % res)
    with pytest.raises(mapio.MapFormatError, match="float32"):
        mapio.load_map(str(tmp_path / "m.yaml"))


def test_image_map_of_a_missing_or_non_image_file_says_so(tmp_path):
    with pytest.raises(mapio.MapFormatError, match="cannot read map image"):
        mapio.load_image_map(str(tmp_path / "none.pgm"), 0.05)
    pytest.importorskip("cv2")  # a file that is not a PGM is handed to OpenCV
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    with pytest.raises(mapio.MapFormatError, match="not an image"):
        mapio.load_image_map(str(tmp_path / "m.yaml"), 0.05)


def test_save_map_refuses_a_yaml_path_that_is_its_own_image(tmp_path):
    with pytest.raises(ValueError, match="both the YAML and its image"):
        mapio.save_map(_grid(), str(tmp_path / "m.pgm"))
    assert not (tmp_path / "m.pgm").exists()
    assert mapio.saved_image_path(str(tmp_path / "m.yaml")) == str(tmp_path / "m.pgm")


def test_map_image_path_is_the_yaml_field_relative_to_the_yaml(tmp_path):
    mapio.save_map(_grid(), str(tmp_path / "m.yaml"))
    g = mapio.load_map(str(tmp_path / "m.yaml"))
    assert mapio.map_image_path(str(tmp_path / "m.yaml"), g.meta) == str(tmp_path / "m.pgm")
    assert mapio.map_image_path(str(tmp_path / "m.yaml"), {"image": "../x.png"}) == str(tmp_path / ".." / "x.png")


def test_trinary_array_is_the_saved_pgm(tmp_path):
    """to_trinary_array (the demo's PNGs and team.png) shows exactly what the PGM holds."""
    data = np.arange(-1, 101, dtype=np.int16).astype(np.int8)[np.arange(40 * 30) % 102].reshape(30, 40)
    g = mapio.Grid(data, 0.05, (0.0, 0.0, 0.0))
    pgm = mapio.save_map(g, str(tmp_path / "m.yaml"))
    raw = open(pgm, "rb").read()
    pix = np.frombuffer(raw[-g.width * g.height:], np.uint8).reshape(g.height, g.width)
    np.testing.assert_array_equal(mapio.to_trinary_array(g), pix)
    assert set(np.unique(pix)) == {0, 205, 254}


def test_saved_origin_has_no_float_noise(tmp_path):
    g = mapio.Grid(np.zeros((3, 4), np.int8), 0.05, (-0.9999999999999993, 2.0000000000000004, 0.0))
    mapio.save_map(g, str(tmp_path / "m.yaml"))
    meta = yaml.safe_load(open(tmp_path / "m.yaml"))
    assert meta["origin"] == [-1.0, 2.0, 0.0]
