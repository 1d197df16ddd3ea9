"""Metrics against hand-computed integrals (constant and ramp errors, sinusoids)."""

import math

import numpy as np
import pytest

from flightcore.metrics import (
    AXES,
    INPUTS,
    Metrics,
    compute_metrics,
    hf_power_share,
    iae,
    integral_abs,
    integral_square,
    itae,
    max_abs_error,
    rmse,
    total_variation_per_s,
    tracking_error,
)
from flightcore.rotations import wrap_angle_array

T_END, DT = 10.0, 1e-3
T = np.linspace(0.0, T_END, round(T_END / DT) + 1)


def test_constant_error():
    e = np.full_like(T, 0.3)
    assert itae(T, e) == pytest.approx(0.3 * T_END**2 / 2, rel=1e-12)
    assert iae(T, e) == pytest.approx(0.3 * T_END, rel=1e-12)
    assert rmse(e) == pytest.approx(0.3)
    assert max_abs_error(-e) == pytest.approx(0.3)
    assert isinstance(iae(T, e), float)


def test_ramp_error():
    a = 0.2
    e = -a * T  # sign does not matter
    assert itae(T, e) == pytest.approx(a * T_END**3 / 3, rel=1e-6)
    assert iae(T, e) == pytest.approx(a * T_END**2 / 2, rel=1e-9)
    assert rmse(e) == pytest.approx(a * T_END / math.sqrt(3), rel=1e-3)
    assert max_abs_error(e) == pytest.approx(a * T_END)


def test_itae_time_from_first_sample():
    t = T + 100.0
    assert itae(t, np.ones_like(t)) == pytest.approx(T_END**2 / 2, rel=1e-12)


def test_angle_errors_wrap():
    assert wrap_angle_array(np.array([math.pi, -math.pi, 3 * math.pi / 2])) == pytest.approx(
        [math.pi, math.pi, -math.pi / 2]
    )
    act = np.zeros((3, 6))
    ref = np.zeros((3, 6))
    ref[:, 5] = math.pi - 0.05
    act[:, 5] = -math.pi + 0.05
    ref[:, 0] = 2.0 * math.pi  # positions are not wrapped
    e = tracking_error(act, ref)
    assert e[:, 5] == pytest.approx([-0.1] * 3)
    assert e[:, 0] == pytest.approx([2 * math.pi] * 3)


def test_effort_and_total_variation_of_a_sine():
    amp, f = 1.5, 2.0
    u = amp * np.sin(2 * math.pi * f * T)
    assert integral_square(T, u) == pytest.approx(amp**2 * T_END / 2, rel=1e-6)
    assert integral_abs(T, u) == pytest.approx(2 * amp * T_END / math.pi, rel=1e-4)  # kinks
    assert total_variation_per_s(T, u) == pytest.approx(4 * amp * f, rel=1e-5)


def test_hf_power_share():
    lo = np.sin(2 * math.pi * 1.0 * T)
    hi = 0.1 * np.sin(2 * math.pi * 20.0 * T)
    assert hf_power_share(T, lo + hi) == pytest.approx(0.01 / 1.01, rel=2e-2)
    assert hf_power_share(T, lo) < 1e-4
    # the linear trend is removed before the FFT: a ramp + 30 Hz is all high-frequency
    assert hf_power_share(T, 3.0 + 2.0 * T + 0.5 * np.sin(2 * math.pi * 30 * T)) == pytest.approx(
        1.0, abs=1e-3
    )
    assert hf_power_share(T, 5.0 + T) == 0.0
    # uneven stamps are resampled
    t2 = np.sort(np.concatenate([T, T[:-1] + 0.3e-3]))
    assert hf_power_share(
        t2, np.sin(2 * math.pi * t2) + 0.1 * np.sin(2 * math.pi * 20 * t2)
    ) == pytest.approx(0.01 / 1.01, rel=3e-2)
    with pytest.raises(ValueError, match="cannot see power above 10 Hz"):
        hf_power_share(np.arange(0.0, 10.0, 0.1), np.zeros(100))


def test_compute_metrics_keys_and_values():
    n = T.size
    act, ref = np.zeros((n, 6)), np.zeros((n, 6))
    ref[:, 2] = 1.0  # 1 m constant z error
    ref[:, 4] = 0.1 * T  # theta ramp error
    u = np.zeros((n, 4))
    u[:, 0] = 6.3765
    u[:, 1] = 0.01 * np.sign(np.sin(2 * math.pi * 50 * T))  # chattering roll torque
    m = compute_metrics(T, act, ref, u)
    assert isinstance(m, Metrics)
    d = m.to_dict()
    assert set(d) >= {"itae", "iae", "rmse", "max_error", "chattering", "effort"}
    for key in ("itae", "iae", "rmse", "max_error"):
        assert tuple(d[key]) == AXES
    assert tuple(d["chattering"]) == INPUTS and tuple(d["effort"]) == INPUTS
    assert set(d["chattering"]["u1"]) == {"tv_per_s", "hf_power_share"}
    assert d["itae"]["z"] == pytest.approx(50.0)
    assert d["itae"]["theta"] == pytest.approx(0.1 * 1000 / 3, rel=1e-6)
    assert d["itae"]["x"] == 0.0
    assert d["effort"]["u1"]["square_integral"] == pytest.approx(6.3765**2 * 10, rel=1e-12)
    assert d["chattering"]["u1"] == {"tv_per_s": 0.0, "hf_power_share": 0.0}
    assert d["chattering"]["u2"]["hf_power_share"] > 0.9
    assert d["chattering"]["u2"]["tv_per_s"] == pytest.approx(0.02 * 100, rel=2e-2)


@pytest.mark.parametrize(
    "args, msg",
    [
        ((np.array([0.0, 0.0, 1.0]), np.zeros(3)), "strictly increasing"),
        ((np.array([0.0]), np.zeros(1)), "at least 2"),
        ((np.array([0.0, 1.0]), np.array([0.0, np.nan])), "NaN"),
        ((np.array([0.0, 1.0, 2.0]), np.zeros(2)), "2 samples but 3"),
    ],
)
def test_bad_logs_named(args, msg):
    with pytest.raises(ValueError, match=msg):
        iae(*args)
