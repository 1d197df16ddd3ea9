"""The navigation EKF's compiled kernels against filterpy, the independent reference.

* On a recorded stream of `sitl run` (benchmarks/ekf_stream.py: 30 s of the Table 6.1 survey,
  take-off included, written when the filter was filterpy's `ExtendedKalmanFilter`): the
  state, covariance, estimate and counters filterpy gave are reproduced to 1e-9 relative.
* Step by step on the same stream: each prediction and each update of the kernels equals
  filterpy's own `ExtendedKalmanFilter.predict` / `.update` started from the same state and
  covariance with the same F, Q, H, R and measurement.
* On random inputs: `ekf_predict` / `ekf_update` against filterpy's `KalmanFilter`.

Each runs compiled and, in CI's NUMBA_DISABLE_JIT=1 job or without numba, as plain Python.
"""

# ruff: noqa: N803  (the filter's matrices keep their textbook names F, P, H, R)
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from filterpy.kalman import ExtendedKalmanFilter, KalmanFilter

from benchmarks.ekf_stream import decode, replay
from flightcore.commander.geo import LocalFrame
from flightcore.estimation import ekf as ekf_mod
from flightcore.estimation.ekf import N_STATES, _propagate, ekf_predict, ekf_update
from flightcore.vehicle.estimator import EkfEstimator

STREAM = Path(__file__).with_name("ekf_stream.npz")
RTOL = 1e-9


def _close(a: np.ndarray, b: np.ndarray, scale: np.ndarray | float) -> float:
    """Largest |a - b| relative to `scale` (the reference's magnitude, per element or per row)."""
    return float(np.max(np.abs(a - b) / scale))


@pytest.fixture(scope="module")
def stream():
    with np.load(STREAM) as d:
        data = {k: d[k] for k in d.files}
    return data, decode(data)


def test_recorded_stream_reproduces_filterpys_answers(stream):
    data, calls = stream
    est = EkfEstimator(LocalFrame(*data["home"].tolist()))
    got = replay(calls, est)
    assert np.array_equal(got["counters"], data["counters"])  # same fusions, rejections, resets
    x_ref = data["x"]
    assert got["x"].shape == x_ref.shape
    # per state: relative to the state's size over the flight (a velocity crosses zero)
    assert _close(got["x"], x_ref, np.maximum(np.abs(x_ref).max(axis=0), 1e-12)) <= RTOL
    p_ref = data["p_upper"]
    # per covariance: relative to its largest entry (cross terms pass through zero)
    assert _close(got["p_upper"], p_ref, np.abs(p_ref).max(axis=1, keepdims=True)) <= RTOL
    s_ref = data["state"]
    assert _close(got["state"], s_ref, np.maximum(np.abs(s_ref).max(axis=0), 1e-12)) <= RTOL


class _Reference(ExtendedKalmanFilter):  # type: ignore[misc]
    def predict_x(self, u):
        dt, f, w = u
        self.x = _propagate(self.x, dt, f, w)


def _filterpy(x: np.ndarray, P: np.ndarray) -> _Reference:
    ref = _Reference(dim_x=N_STATES, dim_z=1)
    ref.x = x.reshape(N_STATES, 1).copy()
    ref.P = P.copy()
    return ref


def test_each_step_equals_filterpys_predict_and_update(stream, monkeypatch):
    """Every kernel call while replaying the stream, redone by filterpy from the same inputs."""
    data, calls = stream
    checked = {"predict": 0, "update": 0}
    worst = [0.0]

    def check(x_new, P_new, ref):
        scale_p = np.abs(ref.P).max()
        worst[0] = max(
            worst[0],
            _close(x_new, ref.x[:, 0], np.maximum(np.abs(ref.x[:, 0]), 1e-6)),
            _close(P_new, ref.P, scale_p),
        )

    real_predict, real_update = ekf_mod.ekf_predict, ekf_mod.ekf_update

    def predict(x, P, F, work, q, dt, fx, fy, fz, wx, wy, wz):
        ref = _filterpy(x, P)
        rate = real_predict(x, P, F, work, q, dt, fx, fy, fz, wx, wy, wz)
        ref.F, ref.Q = F.copy(), np.diag(q)  # F: the kernel's Jacobian at the prior (test_ekf checks it)
        ref.predict(u=(dt, (fx, fy, fz), (wx, wy, wz)))
        check(x, P, ref)
        checked["predict"] += 1
        return rate

    def update(x, P, corr, H, R, y):
        ref = _filterpy(x, P)
        real_update(x, P, corr, H, R, y)
        # filterpy forms y = residual(z, h(x)): with z = y and h(x) = 0 it is y exactly
        zero = np.zeros((H.shape[0], 1))
        ref.update(y.reshape(-1, 1), lambda _x: H, lambda _x: zero, R=R)
        check(x, P, ref)
        checked["update"] += 1

    monkeypatch.setattr(ekf_mod, "ekf_predict", predict)
    monkeypatch.setattr(ekf_mod, "ekf_update", update)
    est = EkfEstimator(LocalFrame(*data["home"].tolist()))
    for c in calls[:3000]:  # 12 s: alignment, the on-ground phase, take-off, every sensor fused
        est.observe(c.t_s, c.frame, None, c.on_ground)
    assert checked["predict"] > 2500 and checked["update"] > 300, checked
    assert worst[0] <= RTOL, worst[0]
    print(f"worst relative difference from filterpy over {checked}: {worst[0]:.2e}")


def _spd(rng: np.random.Generator, n: int) -> np.ndarray:
    a = rng.normal(size=(n, n))
    return a @ a.T + n * np.eye(n)


@pytest.mark.parametrize("seed", range(5))
def test_kernels_equal_filterpy_kalmanfilter_on_random_inputs(seed):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=N_STATES) * 0.3
    P = _spd(rng, N_STATES) * 1e-2
    q = rng.uniform(1e-8, 1e-4, N_STATES)
    f, w, dt = tuple(rng.normal([0, 0, 9.8], 1.0)), tuple(rng.normal(0, 0.5, 3)), 0.004
    F, work = np.empty((N_STATES, N_STATES)), np.empty((N_STATES, N_STATES))
    xk, Pk = x.copy(), P.copy()
    ekf_predict(xk, Pk, F, work, q, dt, *f, *w)
    kf = KalmanFilter(dim_x=N_STATES, dim_z=1)
    kf.x, kf.P = x.reshape(-1, 1).copy(), P.copy()
    kf.predict(F=F, Q=np.diag(q))  # the linear predict: x by F, P = F P F' + Q
    assert _close(Pk, kf.P, np.abs(kf.P).max()) <= RTOL
    assert _close(xk, _propagate(x, dt, f, w), 1.0) <= RTOL
    for m in (1, 4, 6):
        H = np.zeros((m, N_STATES))
        H[np.arange(m), rng.choice(N_STATES, m, replace=False)] = 1.0
        H[0, 15] = 1.0  # a row with two ones, like the barometer's
        R = np.diag(rng.uniform(0.01, 1.0, m))
        z = rng.normal(size=m)
        kf = KalmanFilter(dim_x=N_STATES, dim_z=m)
        kf.x, kf.P = xk.reshape(-1, 1).copy(), Pk.copy()
        y = z - H @ xk
        kf.update(z.reshape(-1, 1), R=R, H=H)
        xu, Pu, corr = xk.copy(), Pk.copy(), np.zeros(6)
        ekf_update(xu, Pu, corr, H, R, y)
        assert _close(xu, kf.x[:, 0], np.maximum(np.abs(kf.x[:, 0]), 1e-3)) <= RTOL
        assert _close(Pu, kf.P, np.abs(kf.P).max()) <= RTOL
        assert np.allclose(corr, (xu - xk)[:6], rtol=0, atol=1e-15)
