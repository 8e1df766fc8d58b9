"""The UKF against FilterPy's UnscentedKalmanFilter (the peer, from PyPI)
on the same slip model, sigma points, noise and data, in both of its
releases: 1.4.5 reuses the propagated sigma points in the update (our
`estimator.redraw = "Reuse"`), 2.0.0 redraws them from the prior after the
prediction (our default, `"Redraw"`)."""

import os
import sys
import time

import numpy as np
import pytest

import wmr
from conftest import SETTINGS, euler, simulated_log, wrap

filterpy = pytest.importorskip("filterpy.kalman")


def _filterpy_modules():
    return {k: v for k, v in sys.modules.items() if k == "filterpy" or k.startswith("filterpy.")}


def load_filterpy_from(path):
    """FilterPy's `kalman` module and version from a `pip install --target`
    directory, beside the installed release: its modules are imported
    afresh from `path` and the installed ones put back afterwards (each
    release's functions keep the modules they were imported with)."""
    saved = _filterpy_modules()
    for k in saved:
        del sys.modules[k]
    sys.path.insert(0, path)
    try:
        import filterpy as top
        import filterpy.kalman as kalman
        return kalman, top.__version__
    finally:
        sys.path.remove(path)
        for k in _filterpy_modules():
            del sys.modules[k]
        sys.modules.update(saved)


def peer(version):
    """FilterPy `version` ("1.4.5", installed by the test extras, or
    "2.0.0", installed by `cargo xtask python` into `$WMR_FILTERPY_2`) and
    the `estimator.redraw` setting that matches it."""
    if version == "1.4.5":
        import filterpy as top
        assert top.__version__ == "1.4.5", top.__version__
        return filterpy, "Reuse"
    path = os.environ.get("WMR_FILTERPY_2")
    if not path:
        pytest.skip("FilterPy 2.0.0 not installed (cargo xtask python installs it)")
    kalman, got = load_filterpy_from(path)
    assert got == version, got
    return kalman, "Redraw"


VERSIONS = ["1.4.5", "2.0.0"]


def mean_with_angle(k):
    """ukf_core::mean_with_angles: linear mean, angle k averaged as wrapped
    differences about the first point."""
    def mean(sigmas, wm):
        m = np.dot(wm, sigmas)
        ref = sigmas[0, k]
        m[k] = wrap(ref + np.dot(wm, wrap(sigmas[:, k] - ref)))
        return m
    return mean


def residual_with_angle(k):
    def residual(a, b):
        d = np.subtract(a, b)
        d[k] = wrap(d[k])
        return d
    return residual


def filterpy_ukf(alpha, beta, kappa, dt, kalman=filterpy):
    s = SETTINGS
    points = kalman.MerweScaledSigmaPoints(6, alpha=alpha, beta=beta, kappa=kappa,
                                             subtract=residual_with_angle(2))
    f = kalman.UnscentedKalmanFilter(
        dim_x=6, dim_z=3, dt=dt, points=points,
        fx=lambda x, dt, u: euler(x, dt, u), hx=lambda x: x[:3],
        x_mean_fn=mean_with_angle(2), z_mean_fn=mean_with_angle(2),
        residual_x=residual_with_angle(2), residual_z=residual_with_angle(2))
    f.x = np.array([s["initial.x"], s["initial.y"], s["initial.theta"], 0.0, 0.0, 0.0])
    f.P = np.diag(s["estimator.p0"])
    f.Q = np.diag(s["estimator.q"])
    f.R = np.diag(np.square(s["sensors.pose_std"]))
    return f


def run_filterpy(f, log):
    t, wl, wr = log["t"], log["omega_l"], log["omega_r"]
    z = np.column_stack([log["x"], log["y"], log["theta"]])
    xs, ps = np.zeros((len(t), 6)), np.zeros((len(t), 6, 6))
    for k in range(len(t)):
        if k > 0:
            f.predict(dt=t[k] - t[k - 1], u=(wl[k], wr[k]))
        if not np.isnan(z[k]).any():
            f.update(z[k])
        xs[k], ps[k] = f.x, f.P
    return xs, ps


def run_ours(log, redraw="Reuse"):
    settings = dict(SETTINGS, **{"estimator.redraw": redraw})
    f = wmr.SlipFilter("paper-line", filter="ukf", set=settings)
    pose = np.column_stack([log["x"], log["y"], log["theta"]])
    return f.batch(log["t"], log["omega_l"], log["omega_r"], pose=pose)


def test_the_wheel_fuses_exactly_when_expected():
    """`cargo xtask python --fma` sets WMR_EXPECT_FUSED=1 and builds the
    wheel with ukf-core's `fma` feature for x86-64-v3, so the agreement
    below is checked with the fused rounding too; every other run expects
    the default wheel, which does not fuse."""
    expected = os.environ.get("WMR_EXPECT_FUSED", "0") == "1"
    assert wmr._native.FUSED is expected


@pytest.mark.parametrize("version", VERSIONS)
def test_the_ukf_matches_filterpy_to_1e_9_at_every_step(log, version):
    kalman, redraw = peer(version)
    data, _, _ = log
    ours = run_ours(data, redraw)
    xs, ps = run_filterpy(filterpy_ukf(0.5, 2.0, 1.0, 0.05, kalman), data)
    dx, dp = np.abs(ours["x"] - xs).max(), np.abs(ours["P"] - ps).max()
    print(f"FilterPy {version}, {redraw}: max |x - x_filterpy| = {dx:.3g}, "
          f"max |P - P_filterpy| = {dp:.3g}")
    assert dx < 1e-9
    assert dp < 1e-9
    # The comparison is not vacuous: the state moved, and readings were
    # fused on 3 rows of 4.
    assert np.abs(xs[-1] - xs[0]).max() > 1.0
    assert ours["fused"].sum() == 300


@pytest.mark.parametrize("version", VERSIONS)
def test_the_agreement_test_can_fail(log, version):
    """A peer with another α, or the other sigma-point setting, is far off."""
    kalman, redraw = peer(version)
    data, _, _ = log
    ours = run_ours(data, redraw)
    xs, _ = run_filterpy(filterpy_ukf(1.0, 2.0, 1.0, 0.05, kalman), data)
    assert np.abs(ours["x"] - xs).max() > 1e-6
    other = run_ours(data, "Redraw" if redraw == "Reuse" else "Reuse")
    xs, _ = run_filterpy(filterpy_ukf(0.5, 2.0, 1.0, 0.05, kalman), data)
    assert np.abs(other["x"] - xs).max() > 1e-6


def test_the_two_filterpy_releases_differ():
    """The second release is really another FilterPy, not the first again."""
    (old, _), (new, _) = peer("1.4.5"), peer("2.0.0")
    assert old is not new
    data, _, _ = simulated_log(rows=200)
    a, _ = run_filterpy(filterpy_ukf(0.5, 2.0, 1.0, 0.05, old), data)
    b, _ = run_filterpy(filterpy_ukf(0.5, 2.0, 1.0, 0.05, new), data)
    assert np.abs(a - b).max() > 1e-6


def best_of(n, fn):
    best = float("inf")
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def test_timing_ours_against_filterpy(capsys):
    """Times both on 2000 rows (best of 3). Ours must be faster; the ratio
    is printed (pytest -s) and recorded in docs/performance.md."""
    data, _, _ = simulated_log(rows=2000)
    ours = best_of(3, lambda: run_ours(data))
    peer = best_of(3, lambda: run_filterpy(filterpy_ukf(0.5, 2.0, 1.0, 0.05), data))
    with capsys.disabled():
        print(f"\n2000 rows: wmr {ours * 1e3:.2f} ms ({ours / 2000 * 1e6:.2f} µs/row), "
              f"FilterPy {peer * 1e3:.1f} ms ({peer / 2000 * 1e6:.1f} µs/row), "
              f"ratio {peer / ours:.0f}x")
    assert ours < peer
