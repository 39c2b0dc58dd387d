"""The align_maps command line: one JSON object on stdout, exit status."""

import json
import os
import subprocess
import sys

from mrslam.mapio import save_map
from test_align_fixtures import make_building, make_pair
import numpy as np

ROOT = os.path.normpath(os.path.join(os.path.dirname(__file__), "..", ".."))
ENV = dict(os.environ, PYTHONPATH=os.path.join(ROOT, "src"))


def run(*args):
    return subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "align_maps")] + list(args),
                          capture_output=True, text=True, env=ENV, timeout=60)


def test_json_output_for_overlapping_pair(tmp_path):
    b = make_building(31)
    ga, gb, true, _ = make_pair(b, np.random.default_rng(4), 0.8)
    save_map(ga, str(tmp_path / "a.yaml"))
    save_map(gb, str(tmp_path / "b.yaml"))
    p = run(str(tmp_path / "a.yaml"), str(tmp_path / "b.yaml"))
    assert p.returncode == 0, p.stderr
    lines = [l for l in p.stdout.splitlines() if l.strip()]
    assert len(lines) == 1
    out = json.loads(lines[0])
    assert set(out) == {"ok", "x", "y", "theta", "inliers", "acceptance", "ms"}
    assert out["ok"] is True
    assert abs(out["x"] - true[0]) < 0.15 and abs(out["y"] - true[1]) < 0.15
    assert 0.0 <= out["acceptance"] <= 1.0


def test_not_found_still_exits_zero(tmp_path):
    ga, _, _, _ = make_pair(make_building(32), np.random.default_rng(0), 0.5)
    gb, _, _, _ = make_pair(make_building(33), np.random.default_rng(1), 0.5)
    save_map(ga, str(tmp_path / "a.yaml"))
    save_map(gb, str(tmp_path / "b.yaml"))
    p = run(str(tmp_path / "a.yaml"), str(tmp_path / "b.yaml"))
    assert p.returncode == 0
    assert json.loads(p.stdout)["ok"] is False


def test_unreadable_input_fails_with_message(tmp_path):
    p = run(str(tmp_path / "missing.yaml"), str(tmp_path / "also_missing.yaml"))
    assert p.returncode != 0
    assert "missing.yaml" in p.stderr
    assert p.stdout.strip() == ""
    (tmp_path / "bad.yaml").write_text("image: nothere.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    p = run(str(tmp_path / "bad.yaml"), str(tmp_path / "bad.yaml"))
    assert p.returncode != 0 and "nothere.pgm" in p.stderr


def test_image_instead_of_yaml_is_a_one_line_error(tmp_path):
    """align_maps tiz_01/map.pgm tiz_01/map.yaml used to end in a UnicodeDecodeError traceback."""
    ga, _, _, _ = make_pair(make_building(34), np.random.default_rng(2), 0.5)
    pgm = save_map(ga, str(tmp_path / "a.yaml"))
    p = run(pgm, str(tmp_path / "a.yaml"))
    assert p.returncode == 2
    assert p.stdout.strip() == ""
    assert "Traceback" not in p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert "a.pgm is not a map YAML" in lines[0] and "map_server YAML" in lines[0]


def test_png_maps_are_aligned(tmp_path):
    """map_server maps whose image is a PNG (not only map_saver's PGM)."""
    import cv2
    b = make_building(31)
    ga, gb, true, _ = make_pair(b, np.random.default_rng(4), 0.8)
    for name, g in (("a", ga), ("b", gb)):
        pgm = save_map(g, str(tmp_path / (name + ".yaml")))
        cv2.imwrite(str(tmp_path / (name + ".png")), cv2.imread(pgm, cv2.IMREAD_UNCHANGED))
        os.remove(pgm)
        text = (tmp_path / (name + ".yaml")).read_text().replace("%s.pgm" % name, "%s.png" % name)
        (tmp_path / (name + ".yaml")).write_text(text)
    p = run(str(tmp_path / "a.yaml"), str(tmp_path / "b.yaml"))
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert out["ok"] is True
    assert abs(out["x"] - true[0]) < 0.15 and abs(out["y"] - true[1]) < 0.15


def test_min_acceptance_outside_0_1_is_refused_before_the_maps_are_read(tmp_path):
    for v in ("nan", "1.5", "-0.1"):
        p = run(str(tmp_path / "a.yaml"), str(tmp_path / "b.yaml"), "--min-acceptance", v)
        assert p.returncode == 2 and "--min-acceptance must be within 0..1" in p.stderr, (v, p.stderr)
        assert p.stdout.strip() == ""
    assert "--min-acceptance A" in run("--help").stdout
