"""Counting-error metrics used in docs/yield.md, against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from survey.counting.detections import Detections
from tools.reports.count_evaluate import count_metrics, frame_scores


def test_count_metrics_known_values():
    m = count_metrics([52, 110, 95], [60, 100, 100])
    # errors -8, +10, -5
    assert m["MAE"] == pytest.approx(23 / 3, abs=0.01)
    assert m["bias"] == pytest.approx(-1.0, abs=0.01)
    assert m["RMSE"] == pytest.approx(math.sqrt((64 + 100 + 25) / 3), abs=0.01)
    assert m["rRMSE"] == pytest.approx(math.sqrt(63) / (260 / 3), abs=0.001)
    t = np.array([60, 100, 100.0])
    assert m["R2"] == pytest.approx(1 - 189 / ((t - t.mean()) ** 2).sum(), abs=0.001)


def test_frame_scores_counts_fragments_and_matches():
    truth = np.array([[0, 0, 40, 10], [100, 100, 140, 110]])
    dets = Detections(
        np.array([[0, 0, 40, 10], [0, 0, 15, 10], [300, 300, 310, 310]]), np.array([0.9, 0.8, 0.7])
    )
    s = frame_scores(dets, truth)
    assert s["recall"] == 0.5 and s["precision"] == pytest.approx(1 / 3, abs=1e-3)
    assert s["fragment_pairs"] == 1  # the 15-px half head inside the whole one
    assert s["count_error_pct"] == 50.0
