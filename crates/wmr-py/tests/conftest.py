"""Shared data for the wmr tests: a seeded slipping-robot log simulated in
numpy, independent of the Rust simulator."""

import numpy as np
import pytest

R_WHEEL, B = 0.125, 0.5  # [robot] of the scenarios below


def wrap(a):
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def euler(x, dt, u):
    """Eq 5 (with eq 9's pose rate), Euler over dt; state [x, y, θ, i_R, i_L, δ]."""
    px, py, th, i_r, i_l, de = x
    vl = R_WHEEL * (1.0 - i_l) * u[0]
    vr = R_WHEEL * (1.0 - i_r) * u[1]
    v, w = 0.5 * (vl + vr), (vr - vl) / B
    out = np.array(x, dtype=float)
    out[0] = px + dt * v * (np.cos(th) + de * np.sin(th))
    out[1] = py + dt * v * (np.sin(th) - de * np.cos(th))
    out[2] = wrap(th + dt * w)
    return out


def simulated_log(rows=400, dt=0.05, seed=7, missing_every=4):
    """Wheel speeds, a slipping truth and noisy camera poses (NaN rows:
    missing; the first row has no reading)."""
    rng = np.random.default_rng(seed)
    t = np.arange(rows) * dt
    wl = 8.0 + 2.0 * np.sin(0.3 * t)
    wr = 8.0 + 2.0 * np.cos(0.2 * t)
    truth = np.zeros((rows, 6))
    truth[0] = [0.0, 0.0, 0.2, 0.05, 0.1, 0.02]
    for k in range(1, rows):
        truth[k] = euler(truth[k - 1], dt, (wl[k], wr[k]))
    std = np.array([0.03, 0.03, 0.02])
    pose = truth[:, :3] + rng.normal(size=(rows, 3)) * std
    pose[::missing_every] = np.nan
    return {"t": t, "omega_l": wl, "omega_r": wr, "x": pose[:, 0], "y": pose[:, 1],
            "theta": pose[:, 2]}, truth, std


@pytest.fixture(scope="session")
def log():
    return simulated_log()


#: The filter's settings, as the scenario's dotted paths.
SETTINGS = {
    "initial.x": 0.1,
    "initial.y": -0.1,
    "initial.theta": 0.25,
    "sensors.kind": "pose",
    "sensors.pose_std": [0.03, 0.03, 0.02],
    "estimator.p0": [1e-2, 1e-2, 1e-2, 1e-2, 1e-2, 1e-2],
    "estimator.q": [1e-5, 1e-5, 1e-5, 1e-4, 1e-4, 1e-4],
    "estimator.initial_slip": {"i_l": 0.0, "i_r": 0.0, "delta": 0.0},
    "estimator.sigma": {"merwe_scaled": {"alpha": 0.5, "beta": 2.0, "kappa": 1.0}},
    # FilterPy's update reuses the propagated sigma points.
    "estimator.redraw": "Reuse",
}
