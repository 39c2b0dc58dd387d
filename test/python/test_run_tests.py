"""The test driver's JUnit reading (tools/run_tests.py): counts, and why a test failed."""

import importlib.util
import os

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
_spec = importlib.util.spec_from_file_location("run_tests",
                                               os.path.join(ROOT, "tools", "run_tests.py"))
run_tests = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(run_tests)

XML = """<?xml version="1.0" encoding="utf-8"?>
<testsuite name="t" tests="4">
  <testcase classname="__main__.C" name="test_ok"/>
  <testcase classname="__main__.C" name="test_skip"><skipped message="no map"/></testcase>
  <testcase classname="__main__.C" name="test_bad"><failure message="" type="">Traceback:
  File "x.py", line 3, in test_bad
    self.assertGreaterEqual(len(rej), 2, rej)
AssertionError: 1 not greater than or equal to 2 : ['rejected packet 900001']
</failure></testcase>
  <testcase classname="__main__.C" name="test_err"><error message="boom" type="RuntimeError"/>
  </testcase>
</testsuite>
"""


def test_counts_and_the_reason_of_each_failure(tmp_path):
    path = tmp_path / "r.xml"
    path.write_text(XML)
    p, f, s, names = run_tests.junit_counts(str(path))
    assert (p, f, s) == (1, 2, 1)
    assert names[0] == ("__main__.C.test_bad -- AssertionError: 1 not greater than or equal to 2 "
                        ": ['rejected packet 900001']")
    assert names[1] == "__main__.C.test_err -- boom"


def test_an_unreadable_file_is_a_failure(tmp_path):
    path = tmp_path / "r.xml"
    path.write_text("<testsuite")
    assert run_tests.junit_counts(str(path))[:3] == (0, 1, 0)


def test_an_xdist_group_suffix_is_dropped_from_the_names(tmp_path):
    path = tmp_path / "r.xml"
    path.write_text('<testsuite><testcase classname="test_m" name="test_a@ports">'
                    '<failure message="AssertionError: x"/></testcase>'
                    '<testcase classname="test_m" name="test_b[a@b]"><error message="e"/></testcase>'
                    '<testcase classname="test_m" name="test_c[a@b]@grp"><error message="e"/></testcase>'
                    '</testsuite>')
    names = run_tests.junit_counts(str(path))[3]
    assert [n.split(" -- ")[0] for n in names] == ["test_m.test_a", "test_m.test_b[a@b]",
                                                   "test_m.test_c[a@b]"]
