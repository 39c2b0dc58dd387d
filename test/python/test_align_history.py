"""TransformHistory: consistency of a teammate's transforms over time."""

import math

import pytest

from mrslam.align import AlignResult, HistoryParams, TransformHistory


def res(x, y, th, inliers=20, acceptance=0.95, ok=True):
    return AlignResult(ok, x, y, th, inliers, acceptance)


def test_first_acceptance_needs_two_agreeing():
    h = TransformHistory()
    assert h.update(res(1.0, 2.0, 0.5)) is None
    acc = h.update(res(1.05, 2.0, 0.51))
    assert acc is not None
    assert abs(acc[0] - 1.025) < 0.01 and abs(acc[2] - 0.505) < 0.01


def test_confirm_one_accepts_immediately():
    h = TransformHistory(HistoryParams(confirm=1))
    assert h.update(res(1.0, 2.0, 0.5)) == pytest.approx((1.0, 2.0, 0.5))


def test_failed_results_change_nothing():
    h = TransformHistory(HistoryParams(confirm=1))
    h.update(res(1.0, 2.0, 0.5))
    assert h.update(res(9, 9, 2.0, ok=False)) == pytest.approx((1.0, 2.0, 0.5))
    assert h.update(None) == pytest.approx((1.0, 2.0, 0.5))


def test_outlier_with_similar_evidence_is_rejected_and_no_jump():
    h = TransformHistory()
    h.update(res(1.0, 2.0, 0.5))
    a = h.update(res(1.02, 2.01, 0.5))
    b = h.update(res(5.0, -3.0, 2.0, inliers=22, acceptance=0.96))
    assert b == a and h.rejected == 1
    c = h.update(res(1.01, 1.99, 0.502))
    assert math.hypot(c[0] - a[0], c[1] - a[1]) < 0.05 and abs(c[2] - a[2]) < 0.01


def test_clearly_better_transform_replaces():
    h = TransformHistory()
    h.update(res(1.0, 2.0, 0.5, inliers=10, acceptance=0.91))
    h.update(res(1.0, 2.0, 0.5, inliers=10, acceptance=0.91))
    new = h.update(res(3.0, 0.0, -1.0, inliers=40, acceptance=0.98))
    assert new == (3.0, 0.0, -1.0)


def test_pending_disagreeing_candidates_do_not_confirm_each_other():
    h = TransformHistory()
    assert h.update(res(0, 0, 0)) is None
    assert h.update(res(3, 0, 0)) is None
    assert h.update(res(0, 3, 1.0)) is None
    assert h.update(res(3.1, 0.05, 0.01)) is not None


def test_angle_wraparound_counts_as_agreement():
    h = TransformHistory()
    h.update(res(0, 0, math.pi - 0.01))
    acc = h.update(res(0, 0, -math.pi + 0.01))
    assert acc is not None and abs(abs(acc[2]) - math.pi) < 0.02
