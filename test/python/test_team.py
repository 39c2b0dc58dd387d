"""Robot table loading and the per-teammate link state machine (mrslam.team)."""
import logging

import pytest

from mrslam import team
from mrslam.team import GOOD_LINK, LOW_LINK, Link, TeamState

DOC = {"robots": [{"prefix": "robot_0", "ip": "127.0.1.1", "radius": 0.2},
                  {"prefix": "robot_1", "ip": "127.0.1.2", "radius": 0.25, "color": "red"},
                  {"prefix": "robot_2", "ip": "127.0.1.3"}]}


def _state(**kw):
    entries = team.parse_robot_table(DOC)
    return TeamState(entries, team.find_self(entries, self_prefix="robot_0"), **kw)


def test_table_parses_and_keeps_extra_keys():
    entries = team.parse_robot_table(DOC)
    assert [e.prefix for e in entries] == ["robot_0", "robot_1", "robot_2"]
    assert entries[1].extra == {"color": "red"} and entries[2].radius == 0.25
    assert team.find_self(entries, self_ip="127.0.1.2").prefix == "robot_1"
    with pytest.raises(team.RobotTableError, match="not in the robot table"):
        team.find_self(entries, self_prefix="robot_9")


def test_find_self_by_prefix_and_ip_must_agree():
    entries = team.parse_robot_table(DOC, "config/robots.yaml")
    assert team.find_self(entries, "robot_1", "127.0.1.2").prefix == "robot_1"
    assert team.find_self(entries, "robot_1", "").prefix == "robot_1"
    # a real robot's address against the loopback table: an error naming both values and the file
    with pytest.raises(team.RobotTableError) as e:
        team.find_self(entries, "robot_1", "10.234.100.20")
    msg = str(e.value)
    assert "10.234.100.20" in msg and "127.0.1.2" in msg and "robot_1" in msg
    assert "config/robots.yaml" in msg and "disagrees" in msg
    # another teammate's address
    with pytest.raises(team.RobotTableError, match=r"gives robot_1 the ip 127\.0\.1\.2 and 127\.0\.1\.3 to robot_2"):
        team.find_self(entries, "robot_1", "127.0.1.3")


def test_find_self_unknown_or_bad_ip_and_nothing_given():
    entries = team.parse_robot_table(DOC, "config/robots.yaml")
    with pytest.raises(team.RobotTableError, match=r"self_ip 10\.234\.100\.20 is not in the robot table "
                                                   r"\(robots_file config/robots\.yaml"):
        team.find_self(entries, self_ip="10.234.100.20")
    with pytest.raises(team.RobotTableError, match="not an IPv4 address"):
        team.find_self(entries, "robot_1", "robot_1")
    with pytest.raises(team.RobotTableError, match="neither self_prefix nor self_ip"):
        team.find_self(entries)
    with pytest.raises(team.RobotTableError, match="config/robots.yaml"):
        team.find_self(entries, self_prefix="robot_9")


def test_find_self_isr_table_with_real_address(tmp_path):
    import os
    isr = os.path.join(os.path.dirname(__file__), "..", "..", "config", "robots_isr.yaml")
    entries = team.load_robot_table(isr)
    assert entries.source == isr
    assert team.find_self(entries, "robot_1", "10.234.100.20").ip == "10.234.100.20"


@pytest.mark.parametrize("doc, field", [
    ({"robots": []}, "robots"),
    ({"robots": [{"prefix": "robot 0", "ip": "127.0.1.1"}]}, "prefix"),
    ({"robots": [{"prefix": "r0", "ip": "999.1.1.1"}]}, "ip"),
    ({"robots": [{"prefix": "r0", "ip": "127.0.1.1", "radius": -1}]}, "radius"),
    ({"robots": [{"prefix": "r0", "ip": "127.0.1.1"}, {"prefix": "r0", "ip": "127.0.1.2"}]}, "duplicate"),
])
def test_table_errors_name_the_field(doc, field):
    with pytest.raises(team.RobotTableError, match=field):
        team.parse_robot_table(doc, "robots.yaml")



def test_missing_field_names_the_unknown_key_and_its_likely_spelling(tmp_path):
    path = tmp_path / "robots.yaml"
    path.write_text("robots:\n  - {prefix: robot_0, ip: 127.0.1.1}\n  - {prefx: alpha, ip: 127.0.1.2}\n")
    with pytest.raises(team.RobotTableError) as e:
        team.load_robot_table(str(path))
    assert str(e.value) == ("%s: robots[1] has no 'prefix' (unknown key 'prefx': did you mean 'prefix'?)"
                            % path)
    # a missing ip, with an extra key that is no typo of it: only the likely typo is named
    with pytest.raises(team.RobotTableError, match=r"robots\[0\] has no 'ip' \(unknown key 'ipp': did you mean "
                                                   r"'ip'\?\)$"):
        team.parse_robot_table({"robots": [{"prefix": "r0", "ipp": "127.0.1.1", "color": "red"}]}, "robots.yaml")
    # unknown keys that resemble no field are still named; no unknown key: what the field is
    with pytest.raises(team.RobotTableError, match=r"has no 'prefix' \(unknown key 'name'\)$"):
        team.parse_robot_table({"robots": [{"name": "r0", "ip": "127.0.1.1"}]}, "robots.yaml")
    with pytest.raises(team.RobotTableError, match=r"robots\[0\] has no 'prefix' \(expected a ROS name like "
                                                   r"robot_0\)$"):
        team.parse_robot_table({"robots": [{"ip": "127.0.1.1"}]}, "robots.yaml")
    # extra keys stay allowed next to complete entries (README: kept, unused by the team layer)
    assert team.parse_robot_table({"robots": [{"prefix": "r0", "ip": "127.0.1.1", "prefx": 1}]})[0].extra == \
        {"prefx": 1}


def test_shipped_tables_load():
    import glob, os
    files = glob.glob(os.path.join(os.path.dirname(__file__), "..", "..", "config", "robots*.yaml"))
    assert files, "config/robots*.yaml missing"
    for f in files:
        assert team.load_robot_table(f)


def test_threshold_and_hysteresis():
    s = _state(quality_threshold=80, hysteresis=5, hold_time=10)
    ev = s.update(0, {"127.0.1.2": Link(79.0)})
    assert [(e.kind, e.prefix) for e in ev] == [("discovered", "robot_1")]
    assert s.active() == []
    ev = s.update(1, {"127.0.1.2": Link(80.0)})
    assert [(e.kind, e.state) for e in ev] == [("state", GOOD_LINK)]
    # hovering just under the threshold inside the band does not flap
    for t, q in enumerate([79, 80, 76, 79, 80, 75.5], start=2):
        assert s.update(t, {"127.0.1.2": Link(q)}) == []
    ev = s.update(9, {"127.0.1.2": Link(74.9)})
    assert [(e.kind, e.state) for e in ev] == [("state", LOW_LINK)]


def test_departure_after_hold_time_and_rediscovery_needs_good_link():
    s = _state(quality_threshold=80, hysteresis=5, hold_time=10)
    s.update(0, {"127.0.1.2": Link(95.0)})
    assert s.active() == ["robot_1"]
    ev = s.update(1, {})
    assert [(e.kind, e.state) for e in ev] == [("state", LOW_LINK)]
    assert s.update(10.9, {}) == []
    ev = s.update(11, {})
    assert [e.kind for e in ev] == ["departed"] and s.discovered() == []
    assert s.update(12, {"127.0.1.2": Link(40.0)}) == []          # weak: stays departed
    ev = s.update(13, {"127.0.1.2": Link(90.0)})
    assert [e.kind for e in ev] == ["discovered", "state"] and s.active() == ["robot_1"]


def test_low_link_present_teammate_departs_after_hold_time():
    s = _state(quality_threshold=80, hysteresis=5, hold_time=5)
    s.update(0, {"127.0.1.3": Link(30.0)})
    assert s.discovered() == ["robot_2"]
    assert [e.kind for e in s.update(5, {"127.0.1.3": Link(30.0)})] == ["departed"]


def test_unknown_ip_is_ignored_and_logged_once(caplog):
    s = _state()
    with caplog.at_level(logging.WARNING, logger="rosout"):
        for t in range(3):
            assert s.update(t, {"127.0.9.9": Link(100.0)}) == []
    assert sum("127.0.9.9" in r.message for r in caplog.records) == 1
    assert s.discovered() == []


def test_description_is_readable():
    s = _state()
    s.update(0, {"127.0.1.2": Link(92.0), "127.0.1.3": Link(40.0)})
    text = s.describe()
    assert text.startswith("Robots: robot_0 (self, 127.0.1.1)")
    assert "robot_1 state 1 (92%)" in text and "Neighbours: 2 Active: 1" in text


def test_bad_parameters_rejected():
    with pytest.raises(ValueError):
        _state(quality_threshold=0)
    with pytest.raises(ValueError):
        _state(quality_threshold=80, hysteresis=90)


def test_clock_jumping_back_restarts_the_hold_time():
    s = _state(quality_threshold=80, hysteresis=5, hold_time=5)
    s.update(100, {"127.0.1.2": Link(95.0)})
    s.update(101, {})                           # state 0 since t = 101
    assert s.update(2, {}) == []                # bag restarted at t = 2
    assert [e.kind for e in s.update(7, {})] == ["departed"]
