"""The AUKF slip-estimating wheeled-mobile-robot filter and controller of
Cui et al., from Rust.

- ``SlipFilter``: the scenario's UKF or AUKF, row by row (``step``) or over
  numpy arrays (``batch``);
- ``run_scenario`` and ``monte_carlo``: dicts of numpy columns, which
  ``pandas.DataFrame`` takes directly;
- ``estimate`` and ``tune``: the filter, the RTS smoother and the noise fit
  over a robot log (a CSV path, a dict of columns or a DataFrame).

Scenarios are a built-in name (``scenarios()``), a TOML file or TOML text;
``set={"estimator.q[3]": 1e-3}`` changes fields by their dotted paths, as
``wmr sweep`` does. Errors raise ``WmrError`` (a ``ValueError``).
"""

import numpy as _np

from . import _native
from ._native import SlipFilter, WmrError, monte_carlo, run_scenario, scenario_toml, scenarios

__version__ = _native.__version__
__all__ = [
    "SlipFilter",
    "WmrError",
    "estimate",
    "monte_carlo",
    "run_scenario",
    "scenario_toml",
    "scenarios",
    "tune",
]

#: The columns a robot log may have (docs/robot-logs.md).
LOG_COLUMNS = (
    "t", "omega_l", "omega_r",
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
