"""FilterPy peer measurement for docs/performance.md.

The same n = 6, m = 3 unicycle model as crates/ukf-core/tests/common/mod.rs
(state [x, y, th, s_v, s_w, delta], input [v, w], pose measurement, wrapped
heading), with FilterPy's UnscentedKalmanFilter and MerweScaledSigmaPoints
(alpha=1, beta=2, kappa=0, the paper's setting).

    pip install filterpy numpy
    python3 docs/bench/filterpy_unicycle.py
"""
import math
import time

import numpy as np
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

U = np.array([1.0, 0.3])
DT = 0.02


def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def fx(x, dt):
    th = x[2]
    v = x[3] * U[0]
    y = x.copy()
    y[0] += dt * v * (math.cos(th) + x[5] * math.sin(th))
    y[1] += dt * v * (math.sin(th) - x[5] * math.cos(th))
    y[2] = wrap(x[2] + dt * x[4] * U[1])
    return y


def hx(x):
    return x[:3].copy()


def residual_x(a, b):
    d = a - b
    d[2] = wrap(d[2])
    return d


def residual_z(a, b):
    d = a - b
    d[2] = wrap(d[2])
    return d


def mean_angle(sigmas, wm, idx):
    x = np.dot(wm, sigmas)
    ref = sigmas[0, idx]
    x[idx] = wrap(ref + np.dot(wm, [wrap(s - ref) for s in sigmas[:, idx]]))
    return x


def main():
    pts = MerweScaledSigmaPoints(6, alpha=1.0, beta=2.0, kappa=0.0, subtract=residual_x)
    f = UnscentedKalmanFilter(
        dim_x=6, dim_z=3, dt=DT, fx=fx, hx=hx, points=pts,
        residual_x=residual_x, residual_z=residual_z,
        x_mean_fn=lambda s, w: mean_angle(s, w, 2),
        z_mean_fn=lambda s, w: mean_angle(s, w, 2),
    )
    f.x = np.array([0.0, 0.0, 0.3, 1.0, 1.0, 0.0])
    f.P = np.diag([0.1, 0.1, 0.05, 0.01, 0.01, 0.01])
    f.Q = np.diag([1e-4, 1e-4, 1e-4, 1e-5, 1e-5, 1e-5])
    f.R = np.diag([0.01, 0.01, 0.005])
    z = np.array([0.02, 0.01, 0.3])
    steps = 5000
    for _ in range(200):
        f.predict()
        f.update(z)
    best = float("inf")
    for _ in range(3):
        t = time.perf_counter()
        for _ in range(steps):
            f.predict()
            f.update(z)
        best = min(best, (time.perf_counter() - t) / steps)
    print(f"filterpy UKF n=6 m=3 predict+update: {best * 1e6:.1f} us/step (best of 3 x {steps})")


if __name__ == "__main__":
    main()
