"""Test driver behind `make test` (see tools/run-tests): gtest, pytest, rostest.

Each suite writes JUnit XML under test-results/; the counts come from those
files, so a crashed binary or a rostest whose node died counts as a failure.
"""

import glob
import os
import re
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
WS = os.path.join(ROOT, ".ws")
RESULTS = os.path.join(ROOT, "test-results")


XDIST_GROUP = re.compile(r"@[^\]@]+$")


def junit_counts(path):
    """(passed, failed, skipped, [failed test names]) from one JUnit XML file."""
    try:
        tree = ET.parse(path)
    except (ET.ParseError, OSError):
        return 0, 1, 0, ["%s: unreadable result file" % os.path.basename(path)]
    passed = failed = skipped = 0
    names = []
    for case in tree.iter("testcase"):
        # pytest-xdist's --dist loadgroup appends "@group" to a grouped test's name: drop it, so
        # the name is the one to pass to pytest
        name = "%s.%s" % (case.get("classname", "?"), XDIST_GROUP.sub("", case.get("name", "?")))
        bad = case.find("failure")
        bad = case.find("error") if bad is None else bad
        if bad is not None:
            failed += 1
            why = _reason(bad)
            names.append(name + (" -- " + why if why else ""))
        elif case.find("skipped") is not None:
            skipped += 1
        else:
            passed += 1
    return passed, failed, skipped, names


def _reason(element, width=400):
    """Why a test failed, on one line, so a CI log's tail says it: the last line of the
    failure's text and message that names an error or an assertion (else their last line)."""
    lines = [ln.strip() for ln in ((element.text or "") + "\n" + (element.get("message") or ""))
             .splitlines() if ln.strip()]
    last = [ln for ln in lines if "Error" in ln or "assert" in ln.lower()] or lines
    return last[-1][:width] if last else ""


def run(cmd, log_path, timeout, env=None):
    """Run cmd, tee its output into log_path; return (exit code, seconds)."""
    t0 = time.time()
    with open(log_path, "w") as log:
        try:
            proc = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, timeout=timeout,
                                  cwd=ROOT, env=env)
            rc = proc.returncode
        except subprocess.TimeoutExpired:
            log.write("\n*** timed out after %d s\n" % timeout)
            rc = 124
    return rc, time.time() - t0


def suite_gtest():
    out = os.path.join(RESULTS, "gtest")
    os.makedirs(out, exist_ok=True)
    binaries = sorted(b for b in glob.glob(os.path.join(WS, "devel", "lib", "mrslam", "test_*"))
                      if os.access(b, os.X_OK) and os.path.isfile(b))
    results = []
    for b in binaries:
        name = os.path.basename(b)
        xml = os.path.join(out, name + ".xml")
        if os.path.exists(xml):
            os.remove(xml)
        rc, secs = run([b, "--gtest_output=xml:" + xml], os.path.join(out, name + ".log"), 600)
        p, f, s, names = junit_counts(xml) if os.path.exists(xml) else (0, 0, 0, [])
        if rc != 0 and f == 0:
            f, names = f + 1, names + ["%s exited %d (see %s.log)" % (name, rc, name)]
        results.append((name, p, f, s, names, secs))
    return results


def pytest_workers():
    """pytest-xdist workers: two (the 2-core target machine), or MRSLAM_PYTEST_WORKERS (0: one
    process); None if that is not a number. Tests that must not overlap would share an
    xdist_group (none needs one today)."""
    workers = os.environ.get("MRSLAM_PYTEST_WORKERS", "2")
    return int(workers) if workers.isdigit() else None


def suite_pytest():
    out = os.path.join(RESULTS, "pytest")
    os.makedirs(out, exist_ok=True)
    xml = os.path.join(out, "pytest.xml")
    if os.path.exists(xml):
        os.remove(xml)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.path.join(ROOT, "src") + os.pathsep + env.get("PYTHONPATH", "")
    workers = pytest_workers()
    xdist = ["-n", str(workers)] + (["--dist", "loadgroup"] if workers > 0 else [])
    rc, secs = run([sys.executable, "-m", "pytest", "test/python", "-q", "-p", "no:cacheprovider"]
                   + xdist + ["--junitxml=" + xml], os.path.join(out, "pytest.log"), 1800, env)
    p, f, s, names = junit_counts(xml) if os.path.exists(xml) else (0, 0, 0, [])
    if rc not in (0, 5) and f == 0:  # 5 = no tests collected, counted as 0 below
        f, names = 1, ["pytest exited %d (see test-results/pytest/pytest.log)" % rc]
    return [("pytest", p, f, s, names, secs)]


def suite_rostest():
    """Every test/rostest/*.test; counts come from the rosunit XML of each <test> it holds."""
    out = os.path.join(RESULTS, "rostest")
    os.makedirs(out, exist_ok=True)
    results = []
    for test_file in sorted(glob.glob(os.path.join(ROOT, "test", "rostest", "*.test"))):
        name = os.path.splitext(os.path.basename(test_file))[0]
        try:
            names = [t.get("test-name") for t in ET.parse(test_file).iter("test")]
        except ET.ParseError as e:
            results.append((name, 0, 1, 0, ["%s is not valid XML: %s" % (name, e)], 0.0))
            continue
        xmls = [os.path.join(out, "mrslam", "rosunit-%s.xml" % n) for n in names]
        for x in xmls + [os.path.join(out, "mrslam", "rostest-%s.xml" % name)]:
            if os.path.exists(x):
                os.remove(x)
        rc, secs = run(["rostest", "--results-base-dir", out, "mrslam", os.path.basename(test_file)],
                       os.path.join(out, name + ".log"), 1200)
        p = f = s = 0
        failed = []
        for n, x in zip(names, xmls):
            if not os.path.exists(x):
                f += 1
                failed.append("%s: no result (the test node did not run or crashed)" % n)
                continue
            pp, ff, ss, nn = junit_counts(x)
            p, f, s, failed = p + pp, f + ff, s + ss, failed + nn
        if rc != 0 and f == 0:
            f, failed = f + 1, failed + ["rostest %s exited %d (see test-results/rostest/%s.log)"
                                         % (name, rc, name)]
        results.append((name, p, f, s, failed, secs))
    return results


# Arguments a launch file requires, for checking it (the same as in CMakeLists.txt).
LAUNCH_CHECK_ARGS = {"robot.launch": ["robot:=robot_0"],
                     "team_robot.launch": ["index:=0", "ip:=127.0.1.1"],
                     "team_bag.launch": ["bags:=none.bag"]}


def suite_launch():
    """roslaunch-check on every launch file (what roslaunch_add_file_check registers)."""
    out = os.path.join(RESULTS, "launch")
    os.makedirs(out, exist_ok=True)
    results = []
    for f in sorted(glob.glob(os.path.join(ROOT, "launch", "*.launch"))):
        name = os.path.basename(f)
        xml = os.path.join(out, name + ".xml")
        if os.path.exists(xml):
            os.remove(xml)
        rc, secs = run([sys.executable, "/usr/share/roslaunch/scripts/roslaunch-check", "-t", "-o", xml, f]
                       + LAUNCH_CHECK_ARGS.get(name, []), os.path.join(out, name + ".log"), 120)
        p, fl, s, names = junit_counts(xml) if os.path.exists(xml) else (0, 0, 0, [])
        if rc != 0 and fl == 0:
            fl, names = 1, ["roslaunch-check %s exited %d" % (name, rc)]
        results.append((name, p, fl, s, names, secs))
    return results


SUITES = {"gtest": suite_gtest, "pytest": suite_pytest, "launch": suite_launch,
          "rostest": suite_rostest}


def main(argv):
    wanted = argv or ["gtest", "pytest", "launch", "rostest"]
    unknown = [w for w in wanted if w not in SUITES]
    if unknown:
        print("run-tests: unknown suite(s) %s; choose from %s" % (unknown, list(SUITES)))
        return 2
    if "pytest" in wanted and pytest_workers() is None:   # before any suite has run
        print("run-tests: MRSLAM_PYTEST_WORKERS must be a number of workers (0: one process), "
              "not %r" % os.environ["MRSLAM_PYTEST_WORKERS"])
        return 2
    total_p = total_f = total_s = 0
    failures = []
    for suite in wanted:
        print("== %s" % suite, flush=True)
        rows = SUITES[suite]()
        sp = sf = ss = 0
        for name, p, f, s, names, secs in rows:
            print("   %-40s %4d passed %3d failed %3d skipped  %6.1f s" % (name, p, f, s, secs),
                  flush=True)
            sp, sf, ss = sp + p, sf + f, ss + s
            failures += ["%s/%s: %s" % (suite, name, n) for n in names]
        print("%s: %d passed, %d failed, %d skipped" % (suite, sp, sf, ss), flush=True)
        total_p, total_f, total_s = total_p + sp, total_f + sf, total_s + ss
    if failures:
        print("\nFailed:")
        for f in failures:
            print("  " + f)
    print("\n%d passed, %d failed, %d skipped" % (total_p, total_f, total_s))
    if total_p + total_f == 0:
        print("run-tests: no test ran", file=sys.stderr)
        return 1
    return 1 if total_f else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
