"""scripts/rviz_for_robot: usage, clear errors, and the renamed config handed to rviz."""
import os
import subprocess
import sys

ROOT = os.path.normpath(os.path.join(os.path.dirname(__file__), "..", ".."))
SCRIPT = os.path.join(ROOT, "scripts", "rviz_for_robot")


def run(*args, path=None, tmp=None):
    env = dict(os.environ)
    if path is not None:
        env["PATH"] = path
    if tmp is not None:
        env["TMPDIR"] = str(tmp)     # the renamed config is written there
    return subprocess.run([sys.executable, SCRIPT] + [str(a) for a in args], capture_output=True, text=True,
                          env=env, timeout=30, stdin=subprocess.DEVNULL)


def test_help_and_missing_arguments():
    p = run("--help")
    assert p.returncode == 0 and "usage: rviz_for_robot CONFIG ROBOT" in p.stdout
    for args in ((), ("only_config.rviz",), ("__name:=rviz_robot_1",)):
        p = run(*args)
        assert p.returncode == 2 and "need CONFIG and ROBOT" in p.stderr and "Traceback" not in p.stderr, args


def test_unreadable_config_and_bad_robot_are_one_line_errors(tmp_path):
    p = run(tmp_path / "nope.rviz", "robot_1")
    assert p.returncode == 2 and "cannot read the rviz config" in p.stderr and "Traceback" not in p.stderr
    (tmp_path / "a.rviz").write_text("Fixed Frame: robot_0/map\n")
    p = run(tmp_path / "a.rviz", "robot 1")
    assert p.returncode == 2 and "not a robot prefix" in p.stderr


def test_rviz_gets_the_renamed_config_and_the_extra_arguments(tmp_path):
    (tmp_path / "a.rviz").write_text("Fixed Frame: robot_0/map\nTopic: /robot_0/global_map\n")
    fake = tmp_path / "bin"
    fake.mkdir()
    (fake / "rviz").write_text('#!/bin/sh\necho "args: $*"\ncat "$2"\n')
    (fake / "rviz").chmod(0o755)
    (tmp_path / "tmp").mkdir()
    p = run(tmp_path / "a.rviz", "robot_2", "--fixed-frame", "x", "__name:=rviz_robot_2", "__log:=/tmp/l.log",
            path=str(fake) + os.pathsep + os.environ["PATH"], tmp=tmp_path / "tmp")
    assert p.returncode == 0, p.stderr
    assert "--fixed-frame x" in p.stdout and "__name" not in p.stdout
    assert "Fixed Frame: robot_2/map" in p.stdout and "/robot_2/global_map" in p.stdout
    assert "robot_0" not in p.stdout.split("\n", 1)[1]
    assert [f.name.startswith("mrslam-robot_2-") for f in (tmp_path / "tmp").iterdir()] == [True]


def test_no_rviz_on_the_path_is_a_clear_error(tmp_path):
    (tmp_path / "a.rviz").write_text("x\n")
    (tmp_path / "tmp").mkdir()
    p = run(tmp_path / "a.rviz", "robot_1", path=str(tmp_path), tmp=tmp_path / "tmp")
    assert p.returncode == 2 and "cannot start rviz" in p.stderr
    assert not list((tmp_path / "tmp").iterdir())     # the copy is removed again
