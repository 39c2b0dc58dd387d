"""The merge_maps command line: rotation units, output size limit, output mode."""

import math
import os
import subprocess
import sys

import numpy as np
import pytest

from mrslam.mapio import Grid, load_map, save_map

ROOT = os.path.normpath(os.path.join(os.path.dirname(__file__), "..", ".."))
ENV = dict(os.environ, PYTHONPATH=os.path.join(ROOT, "src"))


def run(*args):
    return subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "merge_maps")] + [str(a) for a in args],
                          capture_output=True, text=True, env=ENV, timeout=60)


@pytest.fixture
def maps(tmp_path):
    d = np.full((20, 30), -1, np.int8)
    d[2:18, 2:28] = 0
    d[2, 2:28] = 100
    d[2:18, 2] = 100
    save_map(Grid(d, 0.05, (0.0, 0.0, 0.0)), str(tmp_path / "a.yaml"))
    save_map(Grid(d, 0.05, (0.0, 0.0, 0.0)), str(tmp_path / "b.yaml"))
    return str(tmp_path / "a.yaml"), str(tmp_path / "b.yaml")


def test_help_says_theta_is_in_radians_and_offers_degrees():
    p = run("--help")
    assert p.returncode == 0
    text = " ".join(p.stdout.split())
    assert "--theta RAD" in text and "radians" in text
    assert "--theta-deg DEG" in text and "degrees" in text


def test_theta_deg_is_theta_in_radians(maps, tmp_path):
    a, b = maps
    p = run(a, b, "--x", 1.0, "--y", 0.5, "--theta", math.pi / 2, "--out", tmp_path / "rad.yaml")
    assert p.returncode == 0, p.stderr
    assert "warning" not in p.stderr
    p = run(a, b, "--x", 1.0, "--y", 0.5, "--theta-deg", 90, "--out", tmp_path / "deg.yaml")
    assert p.returncode == 0, p.stderr
    rad, deg = load_map(str(tmp_path / "rad.yaml")), load_map(str(tmp_path / "deg.yaml"))
    assert rad.origin == pytest.approx(deg.origin)
    np.testing.assert_array_equal(rad.data, deg.data)
    # and it is a rotation by 90 degrees: B's 1.3 x 0.8 m of known cells stand upright
    ys, xs = np.nonzero(rad.data >= 0)
    assert (ys.max() - ys.min() + 1) > (xs.max() - xs.min() + 1)


def test_theta_and_theta_deg_are_exclusive_and_one_is_required(maps, tmp_path):
    a, b = maps
    p = run(a, b, "--x", 0, "--y", 0, "--theta", 0, "--theta-deg", 0, "--out", tmp_path / "m.yaml")
    assert p.returncode == 2 and "not allowed with" in p.stderr
    p = run(a, b, "--x", 0, "--y", 0, "--out", tmp_path / "m.yaml")
    assert p.returncode == 2 and "--theta" in p.stderr
    assert not (tmp_path / "m.yaml").exists()


def test_theta_beyond_a_turn_warns_that_it_is_radians(maps, tmp_path):
    a, b = maps
    p = run(a, b, "--x", 0, "--y", 0, "--theta", 90, "--out", tmp_path / "m.yaml")
    assert p.returncode == 0, p.stderr
    assert "radians" in p.stderr and "--theta-deg" in p.stderr


def test_absurd_output_size_is_refused_before_allocating(maps, tmp_path):
    """--x 1e6 used to end in numpy's ArrayMemoryError (52.9 GiB) after a long wait."""
    a, b = maps
    p = run(a, b, "--x", 1e6, "--y", 0, "--theta", 0, "--out", tmp_path / "m.yaml")
    assert p.returncode == 2
    assert "Traceback" not in p.stderr and "MemoryError" not in p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert "20000026 x 16 cells" in lines[0] and "limit of 50000000 cells" in lines[0] and "--max-cells" in lines[0]
    assert not (tmp_path / "m.yaml").exists()
    # the limit is a parameter: the known cells of both side by side are 56 x 16 = 896 cells
    p = run(a, b, "--x", 1.5, "--y", 0, "--theta", 0, "--out", tmp_path / "m.yaml", "--max-cells", 895)
    assert p.returncode == 2 and "56 x 16 cells" in p.stderr
    p = run(a, b, "--x", 1.5, "--y", 0, "--theta", 0, "--out", tmp_path / "m.yaml", "--max-cells", 896)
    assert p.returncode == 0, p.stderr
    assert load_map(str(tmp_path / "m.yaml")).data.shape == (16, 56)
    p = run(a, b, "--x", 1.5, "--y", 0, "--theta", 0, "--out", tmp_path / "m.yaml", "--max-cells", 0)
    assert p.returncode == 2 and "--max-cells" in p.stderr


def test_raw_mode_keeps_the_fused_occupancy(tmp_path):
    a = Grid(np.full((4, 4), 70, np.int8), 0.05)
    save_map(a, str(tmp_path / "a.yaml"), mode="raw")
    save_map(a, str(tmp_path / "b.yaml"), mode="raw")
    p = run(tmp_path / "a.yaml", tmp_path / "b.yaml", "--x", 0, "--y", 0, "--theta", 0,
            "--out", tmp_path / "m.yaml", "--mode", "raw")
    assert p.returncode == 0, p.stderr
    m = load_map(str(tmp_path / "m.yaml"))
    assert m.meta["mode"] == "raw"
    assert ((m.data > 70) & (m.data < 100)).all()     # two 70 % reinforce: 84 %, not map_saver's 100
    p = run(tmp_path / "a.yaml", tmp_path / "b.yaml", "--x", 0, "--y", 0, "--theta", 0,
            "--out", tmp_path / "t.yaml")
    assert load_map(str(tmp_path / "t.yaml")).meta["mode"] == "trinary"


def test_an_out_that_is_not_a_yaml_name_is_refused_before_anything_is_written(maps, tmp_path):
    a, b = maps
    for out in ("m.pgm", "m"):
        p = run(a, b, "--x", 0, "--y", 0, "--theta", 0, "--out", tmp_path / out)
        assert p.returncode == 2, (out, p.stderr)
        assert "name the output YAML" in p.stderr and "Traceback" not in p.stderr
        assert not os.path.exists(tmp_path / out) and not os.path.exists(tmp_path / "m.pgm")


def test_an_out_that_would_overwrite_an_input_map_is_refused(maps, tmp_path):
    a, b = maps
    before = {f: open(f, "rb").read() for f in (a, b, a[:-5] + ".pgm", b[:-5] + ".pgm")}
    for out in (a, b, os.path.join(os.path.dirname(a), ".", "b.yml")):
        p = run(a, b, "--x", 1, "--y", 0, "--theta", 0, "--out", out)
        assert p.returncode == 2, (out, p.stderr)
        assert "would overwrite the input map's file" in p.stderr
    assert {f: open(f, "rb").read() for f in before} == before


def test_an_input_image_named_by_another_yaml_is_protected_too(tmp_path):
    d = np.zeros((6, 6), np.int8)
    save_map(Grid(d, 0.05), str(tmp_path / "a.yaml"))
    (tmp_path / "sub").mkdir()
    save_map(Grid(d, 0.05), str(tmp_path / "sub" / "b.yaml"))
    with open(tmp_path / "sub" / "b.yaml") as f:          # b's image is ../out.pgm
        text = f.read().replace("image: b.pgm", "image: ../out.pgm")
    with open(tmp_path / "sub" / "b.yaml", "w") as f:
        f.write(text)
    os.rename(tmp_path / "sub" / "b.pgm", tmp_path / "out.pgm")
    p = run(tmp_path / "a.yaml", tmp_path / "sub" / "b.yaml", "--x", 0, "--y", 0, "--theta", 0,
            "--out", tmp_path / "out.yaml")
    assert p.returncode == 2 and "out.pgm" in p.stderr, p.stderr


def test_resolution_zero_is_refused_not_read_as_the_default(maps, tmp_path):
    a, b = maps
    for r in ("0", "-0.05", "nan"):
        p = run(a, b, "--x", 0, "--y", 0, "--theta", 0, "--out", tmp_path / "m.yaml", "--resolution", r)
        assert p.returncode == 2 and "--resolution must be > 0" in p.stderr, (r, p.stderr)
    p = run(a, b, "--x", 0, "--y", 0, "--theta", 0, "--out", tmp_path / "m.yaml", "--resolution", "0.1")
    assert p.returncode == 0 and load_map(str(tmp_path / "m.yaml")).resolution == pytest.approx(0.1)
