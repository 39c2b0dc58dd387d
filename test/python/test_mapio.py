"""map_server PGM+YAML round trips and bad-input errors for mrslam.mapio."""
import os

import numpy as np
import pytest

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
