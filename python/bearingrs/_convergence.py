"""When a run has converged: the one definition a campaign's rows and an ensemble's
metrics read."""

from __future__ import annotations

from typing import Any

import numpy as np


def convergence_time(t: Any, position_error: Any, tolerance: float) -> float:
    """The first sample time after which the position error stays below ``tolerance``.

    With ``e_k = max_i position_error[k, i]`` (the worst follower at sample ``k``), the
    result is ``t[k*]`` with ``k* = min {k : e_j < tolerance for every j >= k}``: ``t[0]``
    when the error is below the tolerance throughout, and NaN when it is not below it at the
    last sample (the run did not converge within its ``t_final``). Only the samples are
    looked at, so the time is known to the sampling interval.
    """
    e = np.asarray(position_error, dtype=float)
    if e.ndim == 2:
        e = e.max(axis=1)
    t = np.asarray(t, dtype=float)
    below = e < tolerance
    if len(below) == 0 or not below[-1]:
        return float("nan")
    above = np.flatnonzero(~below)
    return float(t[0] if len(above) == 0 else t[above[-1] + 1])
