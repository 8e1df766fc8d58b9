"""The AUKF slip-estimating wheeled-mobile-robot filter and controller of
Cui et al., from Rust.

- ``SlipFilter``: the scenario's UKF or AUKF, row by row (``step``) or over
  numpy arrays (``batch``);
- ``Plant``, ``Reference`` and ``Controller``: the scenario's simulated
  robot (eq 9 and its sensors), reference and controller, stepped once per
  control tick; with ``SlipFilter`` they are the loop ``wmr run`` runs, so
  a user's own plant (``wmr.mujoco``, a robot) can take ``Plant``'s place;
- ``run_scenario`` and ``monte_carlo``: dicts of numpy columns, which
  ``pandas.DataFrame`` takes directly;
- ``estimate`` and ``tune``: the filter, the RTS smoother and the noise fit
  over a robot log (a CSV path, a dict of columns or a DataFrame);
- ``evaluate``: does estimating slip pay on this robot? Pose readings held
  out in windows, every filter and the slip-blind one scored against the
  truth.

Scenarios are a built-in name (``scenarios()``), a TOML file or TOML text;
``set={"estimator.q[3]": 1e-3}`` changes fields by their dotted paths, as
``wmr sweep`` does. Errors raise ``WmrError`` (a ``ValueError``).
"""

import numpy as _np

from . import _native
from ._native import Controller, Plant, Reference, SlipFilter, WmrError, monte_carlo, run_scenario, scenario_toml, scenarios

__version__ = _native.__version__
__all__ = [
    "Controller",
    "Plant",
    "Reference",
    "SlipFilter",
    "WmrError",
    "estimate",
    "evaluate",
    "monte_carlo",
    "run_scenario",
    "scenario_toml",
    "scenarios",
    "tune",
]

#: The columns a robot log may have (docs/robot-logs.md).
LOG_COLUMNS = (
    "t", "omega_l", "omega_r", "v", "omega",
    "x", "y", "theta",
    "odom_x", "odom_y", "odom_theta",
    "heading",
    "vx", "vy", "vtheta",
)


def _log(log):
    """A path stays a path; a mapping or DataFrame becomes float64 columns."""
    if isinstance(log, (str, bytes)) or hasattr(log, "__fspath__"):
        return log
    cols = {}
    for name in LOG_COLUMNS:
        if name in log:
            cols[name] = _np.ascontiguousarray(_np.asarray(log[name], dtype=_np.float64))
    unknown = [k for k in log.keys() if k not in LOG_COLUMNS]
    if unknown:
        raise WmrError(f"log: unknown columns {unknown} (known: {', '.join(LOG_COLUMNS)})")
    return cols


def estimate(log, scenario="paper-line", filter="ukf", set=None):
    """The scenario's filter and the RTS smoother over a robot log.

    Returns the columns of ``estimate.csv`` as numpy arrays, plus
    ``log_likelihood`` and ``channels``.
    """
    return _native.estimate(_log(log), scenario, filter, set)


def tune(log, scenario="paper-line", max_iterations=None, set=None):
    """Fit the diagonal of Q and each channel's R by maximum likelihood.

    Returns ``q``, ``r_std`` (per channel), ``before``, ``after``,
    ``evaluations`` and ``toml`` (a scenario fragment).
    """
    return _native.tune(_log(log), scenario, max_iterations, set)


def _truth(truth):
    """A path stays a path; a mapping or DataFrame becomes its t, x, y, theta."""
    if isinstance(truth, (str, bytes)) or hasattr(truth, "__fspath__"):
        return truth
    return {k: _np.ascontiguousarray(_np.asarray(truth[k], dtype=_np.float64))
            for k in ("t", "x", "y", "theta") if k in truth}


def evaluate(log, truth, scenario="paper-line", holdouts=(1.0, 3.0, 10.0), every=None,
             offset=None, tune=True, set=None):
    """Hold the log's pose readings out for ``holdouts`` seconds every
    ``every`` s (default 20) from ``offset`` s (default 10), run every
    filter of the scenario and the slip-blind one (with the scenario's noise
    and, with ``tune``, the fitted noise), and score their filtered poses
    against ``truth`` (a ``truth.csv`` path or columns ``t, x, y, theta``).

    Returns columns, one row per filter, noise and hold-out length:
    ``filter, noise, holdout, windows, steps, mean, end, max, consistent,
    fused``.
    """
    return _native.evaluate(_log(log), _truth(truth), scenario, list(holdouts), every,
                            offset, tune, set)
