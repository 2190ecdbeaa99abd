"""The sampled outputs of a simulation."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, overload

import numpy as np
from numpy.typing import NDArray


class ParameterEstimates(Sequence):
    """The followers' parameter estimates: item ``i`` is follower ``i``'s ``(K, r_i)`` array.

    All estimates sit in one ``(K, sum_i r_i)`` array, :attr:`stacked`; the items are views
    of its columns, made when asked for, so that a formation of 10^6 followers does not
    hold 10^6 array objects.
    """

    def __init__(self, stacked: np.ndarray, n_params: Any):
        #: Every follower's estimates side by side, ``(K, sum_i r_i)``.
        self.stacked = np.asarray(stacked, dtype=float)
        counts = np.asarray(n_params, dtype=np.int64).reshape(-1)
        self.offsets = np.concatenate(([0], np.cumsum(counts)))
        if self.stacked.ndim != 2 or self.stacked.shape[1] != self.offsets[-1]:
            raise ValueError(
                f"stacked estimates of shape {self.stacked.shape} do not hold "
                f"{int(self.offsets[-1])} parameters in columns"
            )

    @classmethod
    def from_arrays(cls, arrays: Any, samples: int) -> ParameterEstimates:
        """From one ``(K, r_i)`` array per follower."""
        arrays = [np.asarray(a, dtype=float).reshape(samples, -1) for a in arrays]
        stacked = np.concatenate(arrays, axis=1) if arrays else np.zeros((samples, 0))
        return cls(stacked, [a.shape[1] for a in arrays])

    def __len__(self) -> int:
        return len(self.offsets) - 1

    @overload
    def __getitem__(self, i: int) -> np.ndarray: ...
    @overload
    def __getitem__(self, i: slice) -> list[np.ndarray]: ...
    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        k = int(i)
        if k < 0:
            k += len(self)
        if not 0 <= k < len(self):
            raise IndexError(f"follower index {i} out of range for {len(self)} followers")
        return self.stacked[:, self.offsets[k] : self.offsets[k + 1]]

    def __repr__(self) -> str:
        return f"ParameterEstimates({len(self)} followers, stacked {self.stacked.shape})"


class Result:
    """What a simulation recorded at its ``K`` samples, in the user's agent numbering.

    Attributes
    ----------
    t : (K,)
    q, qdot, target : (K, n, d)
        Positions, velocities and target positions of all agents (leaders' targets are
        their own positions).
    eta : (K, w)
        The leader system's state.
    eta_hat : (K, n_f, w)
        Observer states of the followers (ascending).
    s, tau : (K, n_f, d)
        Sliding variables and control inputs.
    theta_hat : ParameterEstimates
        Parameter estimates of each follower: ``theta_hat[i]`` is ``(K, r_i)``; all of them
        as one ``(K, sum r_i)`` array in ``theta_hat.stacked``.
    position_error : (K, n_f)
        ``|q_i - q*_i|``.
    min_distance : (K,)
        Least distance over all pairs of agents.
    V1, V2 : (K,)
        The paper's Lyapunov functions (``V2`` is NaN where ``P_f`` is not available).
    scenario : Scenario or None
        The scenario that produced it.
    """

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    qdot: NDArray[np.float64]
    target: NDArray[np.float64]
    eta: NDArray[np.float64]
    eta_hat: NDArray[np.float64]
    s: NDArray[np.float64]
    tau: NDArray[np.float64]
    position_error: NDArray[np.float64]
    min_distance: NDArray[np.float64]
    V1: NDArray[np.float64]
    V2: NDArray[np.float64]
    theta_hat: ParameterEstimates
    scenario: Any
    metadata: dict[str, Any]

    _ARRAYS = (
        "t",
        "q",
        "qdot",
        "target",
        "eta",
        "eta_hat",
        "s",
        "tau",
        "position_error",
        "min_distance",
        "V1",
        "V2",
    )

    def __init__(self, data: dict[str, Any], scenario: Any = None):
        # the record of a run: its arrays are read-only (a view or copy a user takes may be
        # written, the result's own are not), its scenario an immutable value
        for name in self._ARRAYS:
            arr = np.asarray(data[name])
            arr.setflags(write=False)
            setattr(self, name, arr)
        if "theta_hat_stacked" in data:
            self.theta_hat = ParameterEstimates(data["theta_hat_stacked"], data["n_params"])
        else:
            self.theta_hat = ParameterEstimates.from_arrays(data["theta_hat"], len(self.t))
        self.theta_hat.stacked.setflags(write=False)
        self.scenario = scenario
        self.metadata: dict[str, Any] = {}
        # what the run's options asked for besides the samples (see ``simulate``)
        self.events: list[Any] = []
        self.stats: dict[str, Any] = {}
        self.terminated_by: Any = None
        self.error_estimate: NDArray[np.float64] | None = None

    def __eq__(self, other: object) -> bool:
        """Equal when every recorded array is equal bit for bit (NaN where NaN) and the
        scenarios are equal."""
        if not isinstance(other, Result):
            return NotImplemented
        arrays = [*self._ARRAYS]
        return (
            all(
                getattr(self, k).shape == getattr(other, k).shape
                and bool(np.array_equal(getattr(self, k), getattr(other, k), equal_nan=True))
                for k in arrays
            )
            and np.array_equal(self.theta_hat.offsets, other.theta_hat.offsets)
            and bool(
                np.array_equal(self.theta_hat.stacked, other.theta_hat.stacked, equal_nan=True)
            )
            and self.scenario == other.scenario
        )

    __hash__ = None  # type: ignore[assignment]  # a record of arrays, compared by value

    @property
    def agents(self) -> list[Any]:
        """The agents' labels by index (the nodes of a networkx graph the formation came
        from, else ``0 .. n-1``): ``q[:, k]`` is agent ``agents[k]``."""
        if self.scenario is None:
            return list(range(self.q.shape[1]))
        return self.scenario.formation.agents

    @property
    def followers(self) -> list[int]:
        """Followers in the order of the follower axes."""
        return list(self.scenario.formation.followers) if self.scenario is not None else []

    @property
    def theta_tilde(self) -> list[np.ndarray]:
        """``theta_hat_i - theta_i`` of every follower."""
        models = self.scenario.model_list()
        return [th - m.theta for th, m in zip(self.theta_hat, models)]

    def save(self, path: Any) -> Any:
        """Writes the result (``.npz``) with its scenario and the versions that made it."""
        return save(self, path)

    @staticmethod
    def load(path: Any) -> Result:
        """Reads a result written by :meth:`save`."""
        return load(path)

    def to_xarray(self):
        """The result as an ``xarray.Dataset`` (optional dependency xarray): dimensions
        ``time``, ``agent`` (with ``label`` and ``role`` coordinates), ``follower``, ``axis``
        (``x``, ``y`` (, ``z``)), ``eta_index`` and ``parameter``; ``theta_hat`` over
        ``(time, follower, parameter)``, NaN where ``theta_mask`` is False (a follower with
        fewer parameters); units and descriptions in each variable's ``attrs``."""
        return to_xarray(self)

    def animate(self, **kwargs: Any):
        """The formation over time as a :class:`~bearingrs.plotting.FormationAnimation`:
        it plays inline as a notebook cell's value and saves with ``.save("x.gif")`` (or
        ``.mp4`` where ffmpeg is installed, or ``.html``). Keywords (``fps``,
        ``max_frames``, ``dpi``, ``path``) are those of :func:`bearingrs.plotting.animate`."""
        from . import plotting

        return plotting.animate(self, **kwargs)

    def to_dataframe(self):
        """The result as a tidy ``pandas.DataFrame`` (optional dependency pandas): one row
        per sample time and agent, with ``t``, ``agent`` (label), ``index``, ``role``,
        position, velocity, target, error components and ``position_error``."""
        from ._tables import result_frame

        return result_frame(self)

    def __len__(self) -> int:
        return len(self.t)

    def report(self, path: Any, **options: Any) -> Any:
        """Writes one self-contained HTML page (offline, no external resources): the
        scenario, the check of every assumption, the Proposition 1 certificate with every
        term, this run's summary, every figure and the animation. ``options``:
        ``safety_distance``, ``check``, ``certificate``, ``title``, ``animation``; see
        :func:`bearingrs.html_report.write`."""
        from . import html_report

        return html_report.write(self, path, **options)

    def _repr_html_(self) -> str:
        from ._html import result_html

        return result_html(self)

    def summary(self) -> dict[str, float]:
        """The numbers a person asks first."""
        return {
            "t_final": float(self.t[-1]),
            "samples": len(self.t),
            "final_max_position_error": float(self.position_error[-1].max()),
            "max_position_error": float(self.position_error.max()),
            "min_distance": float(self.min_distance.min()),
            "V1_initial": float(self.V1[0]),
            "V1_final": float(self.V1[-1]),
            "V2_initial": float(self.V2[0]),
            "V2_final": float(self.V2[-1]),
        }

    def safety_verdict(self, safety_distance: float) -> dict[str, Any]:
        """Whether the simulated trajectory keeps the safety distance once its integration
        error is counted (a run with ``estimate_error=True``). A pair's distance is off by
        at most the sum of the two positions' errors, so at each sample the least distance
        lies within ``2 max_i e_i`` of the simulated one: ``"kept"`` when the least
        simulated distance less that is ``>= safety_distance`` at every sample, ``"lost"``
        when the least distance plus it is below ``safety_distance`` at some sample,
        ``"undecided"`` otherwise. About the samples only (run with ``sample_every=1``, or
        add ``br.events.min_distance_below(gamma)``, to see between them), and as good as
        the error estimate, which is asymptotic, not a bound. Beside it, Proposition 1's
        verdict is ``scenario.certificate(gamma).holds``."""
        from ._arrays import finite_scalar
        from .errors import InvalidInput

        gamma = finite_scalar("safety_distance", safety_distance)
        if self.error_estimate is None:
            raise InvalidInput(
                "estimate_error: this result has no error estimate; simulate with "
                "estimate_error=True"
            )
        spread = 2.0 * self.error_estimate.max(axis=1)
        lower = self.min_distance - spread
        upper = self.min_distance + spread
        k = int(np.argmin(lower))
        if float(lower.min()) >= gamma:
            verdict = "kept"
        elif float(upper.min()) < gamma:
            verdict = "lost"
        else:
            verdict = "undecided"
        return {
            "safety_distance": gamma,
            "verdict": verdict,
            "least_distance": float(self.min_distance.min()),
            "least_distance_less_error": float(lower[k]),
            "at_time": float(self.t[k]),
            "largest_error_estimate": float(self.error_estimate.max()),
        }

    def assumption_2(self, safety_distance: float = 0.0):
        """The paper's Assumption 2 (no collisions) on this trajectory, as a
        :class:`~bearingrs.report.CheckItem`: the least distance between two agents over the
        samples against ``safety_distance`` (``> 0`` when it is 0, ``>=`` otherwise).

        A check at the samples only: between two samples agents may come closer than any
        sample shows. Before a run, ``Scenario.check()`` reports Assumption 2 on the target
        and ``Scenario.certificate(gamma)`` (Proposition 1) proves it for all time.
        """
        from .report import CheckItem

        gamma = float(safety_distance)
        if not (np.isfinite(gamma) and gamma >= 0):
            from .errors import InvalidInput

            raise InvalidInput(
                f"safety_distance: {safety_distance!r}; expected a finite number >= 0"
            )
        dist = np.asarray(self.min_distance, dtype=float)
        k = int(np.argmin(dist))
        value = float(dist[k])
        detail = f"least at t = {float(self.t[k]):.6g} (sample {k} of {len(dist)})"
        q = np.asarray(self.q[k], dtype=float)
        if q.ndim == 2 and 2 <= q.shape[0] <= 1000:
            gaps = np.linalg.norm(q[:, None, :] - q[None, :, :], axis=-1)
            gaps[np.diag_indices_from(gaps)] = np.inf
            i, j = np.unravel_index(int(np.argmin(gaps)), gaps.shape)
            detail += f", agents {min(i, j)} and {max(i, j)}"
        relation = ">" if gamma == 0 else ">="
        passed = bool(value > gamma) if gamma == 0 else bool(value >= gamma)
        return CheckItem(
            name="Assumption 2",
            condition=(
                "no collisions along the run: least distance over the samples "
                + ("> 0" if gamma == 0 else ">= the safety distance")
            ),
            value=value,
            relation=relation,
            threshold=gamma,
            passed=passed,
            detail=detail,
        )

    def __repr__(self) -> str:
        n = self.q.shape[1] if self.q.ndim == 3 else 0
        return f"Result(samples={len(self.t)}, n={n}, t_final={self.t[-1]:.4g})"


def _versions() -> dict[str, str]:
    import platform

    from . import _core

    return {
        "bearingrs": _core.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
    }


def save(result: Result, path: Any) -> Any:
    """Writes ``result`` to ``path`` (``.npz``): every array, the scenario as TOML text and
    the versions that made it. The file is written beside its place and renamed into it, so
    that an interrupted save leaves no half file; a folder that cannot be written raises
    :class:`~bearingrs.errors.OutputError` naming the file."""
    import json
    import os
    import pathlib
    import tempfile

    from . import _scenario_writer
    from .errors import OutputError

    p = pathlib.Path(path)
    arrays = {name: getattr(result, name) for name in Result._ARRAYS}
    arrays["theta_hat_stacked"] = result.theta_hat.stacked
    arrays["n_params"] = np.diff(result.theta_hat.offsets)
    meta = {"versions": _versions(), "n_followers": len(result.theta_hat)}
    if result.scenario is not None:
        meta["scenario_toml"] = _scenario_writer.dumps(
            _scenario_writer.to_document(result.scenario)
        )
    arrays["metadata"] = np.array(json.dumps(meta))
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".part", dir=p.parent or ".")
        with os.fdopen(fd, "wb") as fh:
            np.savez_compressed(fh, **arrays)
        os.replace(tmp, p)
        tmp = None
    except OSError as exc:
        raise OutputError(f"path: {p} cannot be written ({exc.strerror})", path=p) from None
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass
    return p


def load(path: Any, max_bytes: int | None = None) -> Result:
    """Reads a result written by :meth:`Result.save`, with its scenario.

    Nothing in the file is trusted (see ``bearingrs._result_file``): the archive's sizes
    are checked before it is read, arrays are parsed from their headers (never unpickled)
    and checked for dtype and shape, and the scenario against the arrays. A file that is not
    a result (a scenario file, a damaged or crafted archive) raises
    :class:`~bearingrs.errors.InvalidFile` naming the file and, where it applies, the
    member. ``max_bytes`` bounds the uncompressed bytes read (default 8 GiB, the default
    output budget of a run).
    """
    from . import _result_file
    from .errors import BearingError, InvalidFile

    fields, meta, toml = _result_file.read(path, max_bytes)
    scenario = _result_file.scenario(path, toml, fields) if toml is not None else None
    try:
        res = Result(fields, scenario)
    except BearingError:
        raise
    except Exception as exc:  # checked above; kept so that no raw error can escape
        raise InvalidFile(f"path: {path}: not a readable result ({exc})", path=path) from exc
    res.metadata = meta
    return res


def to_xarray(result: Result):
    """The result as an ``xarray.Dataset`` (needs the optional dependency xarray); see
    :meth:`Result.to_xarray`."""
    from ._tables import result_dataset

    return result_dataset(result)
