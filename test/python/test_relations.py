"""Tests of mrslam.relations (Kuemmerle et al. 2009 metric) on hand-computed cases."""

import json
import math

import pytest

from mrslam import relations as rel


def write(tmp_path, name, rows):
    p = tmp_path / name
    p.write_text(''.join(' '.join(repr(float(v)) for v in r) + '\n' for r in rows))
    return str(p)


def test_perfect_trajectory_has_zero_error():
    traj = [(0.0, (0.0, 0.0, 0.0)), (1.0, (1.0, 0.0, 0.0)), (2.0, (1.0, 1.0, math.pi / 2))]
    rels = [(0.0, 1.0, (1.0, 0.0, 0.0)), (1.0, 2.0, (0.0, 1.0, math.pi / 2)),
            (0.0, 2.0, (1.0, 1.0, math.pi / 2))]
    r = rel.evaluate(traj, rels)
    assert r['n'] == 3 and r['n_skipped'] == 0
    assert r['trans']['mean'] == pytest.approx(0.0, abs=1e-12)
    assert r['rot']['max'] == pytest.approx(0.0, abs=1e-9)


def test_translation_error_is_measured_in_the_relation_frame():
    # Robot at (1, 2) facing +y moves 1 m forward; ground truth says 1.1 m.
    traj = [(0.0, (1.0, 2.0, math.pi / 2)), (1.0, (1.0, 3.0, math.pi / 2))]
    r = rel.evaluate(traj, [(0.0, 1.0, (1.1, 0.0, 0.0))])
    assert r['trans']['mean'] == pytest.approx(0.1)
    assert r['rot']['mean'] == pytest.approx(0.0, abs=1e-9)
    assert r['trans_sq_mean'] == pytest.approx(0.01)


def test_rotation_error_in_degrees():
    traj = [(0.0, (0.0, 0.0, 0.0)), (1.0, (0.0, 0.0, math.pi / 2))]
    r = rel.evaluate(traj, [(0.0, 1.0, (0.0, 0.0, math.pi / 2 + 0.1))])
    assert r['rot']['mean'] == pytest.approx(math.degrees(0.1))
    assert r['rot_sq_mean'] == pytest.approx(math.degrees(0.1) ** 2)
    assert r['trans']['mean'] == pytest.approx(0.0, abs=1e-12)


def test_error_composes_rotation_and_translation():
    # Estimated: 1 m forward; truth: turned 90 deg then... e = gt^-1 (+) est.
    traj = [(0.0, (0.0, 0.0, 0.0)), (1.0, (1.0, 0.0, 0.0))]
    r = rel.evaluate(traj, [(0.0, 1.0, (0.0, 1.0, math.pi / 2))])
    # gt^-1 = (-1, 0, -pi/2) in gt frame; (+) (1, 0, 0) -> (-1, -1, -pi/2)
    assert r['trans']['mean'] == pytest.approx(math.sqrt(2.0))
    assert r['rot']['mean'] == pytest.approx(90.0)


def test_angle_wraps():
    traj = [(0.0, (0.0, 0.0, 3.1)), (1.0, (0.0, 0.0, -3.1))]
    r = rel.evaluate(traj, [(0.0, 1.0, (0.0, 0.0, 2 * math.pi - 6.2))])
    assert r['rot']['mean'] == pytest.approx(0.0, abs=1e-9)


def test_statistics_over_several_relations():
    traj = [(0.0, (0.0, 0.0, 0.0)), (1.0, (1.0, 0.0, 0.0)), (2.0, (2.0, 0.0, 0.0))]
    rels = [(0.0, 1.0, (1.1, 0.0, 0.0)), (1.0, 2.0, (1.3, 0.0, 0.0))]
    r = rel.evaluate(traj, rels)
    assert r['n'] == 2
    assert r['trans']['mean'] == pytest.approx(0.2)
    assert r['trans']['std'] == pytest.approx(0.1)  # population std of {0.1, 0.3}
    assert r['trans']['max'] == pytest.approx(0.3)
    assert r['trans_sq_mean'] == pytest.approx((0.01 + 0.09) / 2)


def test_timestamps_match_nearest_within_tolerance():
    traj = [(10.0, (0.0, 0.0, 0.0)), (10.5, (5.0, 0.0, 0.0)), (11.0, (1.0, 0.0, 0.0))]
    rels = [(10.004, 10.996, (1.0, 0.0, 0.0)),   # matches 10.0 and 11.0
            (10.0, 12.0, (1.0, 0.0, 0.0))]       # 12.0 has no pose
    r = rel.evaluate(traj, rels, tolerance=0.01)
    assert r['n'] == 1 and r['n_skipped'] == 1
    assert r['trans']['mean'] == pytest.approx(0.0, abs=1e-12)


def test_no_match_gives_none_statistics():
    r = rel.evaluate([(0.0, (0, 0, 0))], [(5.0, 6.0, (1, 0, 0))])
    assert r['n'] == 0 and r['trans']['mean'] is None and r['trans_sq_mean'] is None


def test_cli_reads_files_and_prints_json(tmp_path, capsys):
    traj = write(tmp_path, 'trajectory.txt', [(0, 0, 0, 0), (1, 1, 0, 0)])
    rels = write(tmp_path, 'x.relations', [(0, 1, 1.1, 0, 0, 0, 0, 0)])
    assert rel.main([traj, rels]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out['n'] == 1
    assert out['trans']['mean'] == pytest.approx(0.1)


def test_cli_bad_file(tmp_path, capsys):
    bad = write(tmp_path, 'bad.txt', [(0, 1)])
    assert rel.main([bad, bad]) == 2
    assert 'expected at least' in capsys.readouterr().err


def test_cli_help_states_every_field_with_its_unit(capsys):
    with pytest.raises(SystemExit) as e:
        rel.main(['--help'])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert 'rotation in degrees' in out and 'translation in metres' in out
    fields = {}
    for line in out.split('printed fields (JSON):', 1)[1].splitlines():
        parts = line.split(None, 1)
        if line.startswith('  ') and not line.startswith('   ') and len(parts) == 2:
            fields[parts[0]] = parts[1]
    assert set(fields) == {'n', 'n_skipped', 'trans', 'rot', 'trans_sq_mean', 'rot_sq_mean', 'units'}
    assert '[m]' in fields['trans'] and '[deg]' in fields['rot']
    assert '[m^2]' in fields['trans_sq_mean'] and '[deg^2]' in fields['rot_sq_mean']


def test_cli_prints_the_units_beside_the_unchanged_keys(tmp_path, capsys):
    traj = write(tmp_path, 'trajectory.txt', [(0, 0, 0, 0), (1, 1, 0, 0)])
    rels = write(tmp_path, 'x.relations', [(0, 1, 1.0, 0, 0, 0, 0, 0.1)])
    assert rel.main([traj, rels]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {'n', 'n_skipped', 'trans', 'rot', 'trans_sq_mean', 'rot_sq_mean', 'units'}
    assert out['units'] == {'trans': 'm', 'rot': 'deg', 'trans_sq_mean': 'm^2', 'rot_sq_mean': 'deg^2'}
    assert out['rot']['mean'] == pytest.approx(math.degrees(0.1))
    # the library's summary is unchanged (no units key for its Python users)
    assert 'units' not in rel.evaluate(rel.load_trajectory(traj), rel.load_relations(rels))


def test_load_trajectory_keeps_the_files_order_on_request(tmp_path):
    traj = write(tmp_path, 'trajectory.txt', [(0.0, 0, 0, 0), (2.0, 2, 0, 0), (1.0, 1, 0, 0)])
    assert [t for t, _ in rel.load_trajectory(traj)] == [0.0, 1.0, 2.0]
    assert [t for t, _ in rel.load_trajectory(traj, sort=False)] == [0.0, 2.0, 1.0]
