"""Both sides of the truth over a family of initial sets: the least distance Proposition 1
certifies over each whole set, the worst case a search finds in it, and the worst case of
random sampling with the same budget.

For every set, ``certified <= true worst <= found``: the certified bound holds for every
initial state of the set, and a found value is the least distance of an actual run.
"""

from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numpy as np

from ._arrays import integer
from ._observer_blocks import observer_blocks
from .errors import InvalidInput
from .falsification import _check_client, _check_over, falsify
from .scenario import Scenario
from .sets import Ball, Box

__all__ = ["conservativeness", "set_bounds"]

#: The columns of :func:`conservativeness`, after ``member``.
COLUMNS = (
    "q_tilde0_max",
    "D_bar_max",
    "paper_bound",
    "sharp_bound",
    "certified",
    "falsified",
    "sampled",
    "gap",
)


def _sup_norm(region: Any, center: np.ndarray) -> float:
    """``sup |x - center|`` over a box or a ball (values, not offsets)."""
    if isinstance(region, Box):
        far = np.maximum(np.abs(region.lo - center), np.abs(region.hi - center))
        return float(np.sqrt(np.sum(far**2)))
    assert isinstance(region, Ball)
    return float(np.linalg.norm(center)) + region.radius


def set_bounds(sc: Scenario, over: Mapping[str, Any]) -> dict[str, float]:
    """The least distance Proposition 1 guarantees for every initial state of the set
    ``over`` (the scenario's other fields held), in the paper's form and the sharper form.

    Supported sets: ``initial.follower_positions`` (a box or ball, of values or around the
    target) and ``initial.eta_tilde`` (a box or ball of values). With ``|q~_f(0)|^+`` and
    ``D_bar^+`` the suprema over the set of ``|q~_f(0)|`` and of ``D_bar``:
    ``paper = T - sqrt(n) (|q~_f(0)|^+ + D_bar^+ / lambda)`` and
    ``sharp = T - c max(|q~_f(0)|^+, D_bar^+ / lambda)``, each at most the bound of every
    member since both forms grow with both terms. The positions reach ``D_bar`` only
    through ``s^T M(q) s`` in ``V1(0)``, bounded by the models' inertia upper bounds; the
    observer error only through ``V2(0) <= lambda_max(P_f) |eta_tilde(0)|^2``. NaN when a
    premise of the certificate fails or a set is of another field.
    """
    over = _check_over(sc, over)
    nan = {k: float("nan") for k in ("q_tilde0_max", "D_bar_max", "paper_bound", "sharp_bound")}
    unsupported = set(over) - {"initial.follower_positions", "initial.eta_tilde"}
    cert = sc.certificate(0.0)
    if unsupported or not cert.valid:
        return nan
    f = sc.formation
    target_f = np.asarray(f.target(sc.initial.leader_positions))[f.followers]
    q_max = float(cert.q_tilde0)
    d_s, d_v = float(cert.D_s), float(cert.D_v)
    if "initial.follower_positions" in over:
        region = over["initial.follower_positions"]
        center = np.zeros_like(target_f) if region.around == "target" else target_f
        q_max = _sup_norm(region, center)
        models = sc.model_list()
        s = np.asarray(sc.initial.s if sc.initial.s is not None else np.zeros_like(target_f))
        if sc.initial.follower_velocities is not None and sc.initial.s is None:
            return nan  # s(0) would move with the positions
        uppers = [m.inertia_upper_bound for m in models]
        if np.any(s != 0) and any(u is None for u in uppers):
            return nan
        q0 = sc.initial.follower_positions
        at_now = sum(float(si @ m.inertia(qi) @ si) for si, m, qi in zip(s, models, q0))
        at_most = sum(float(si @ si) * (u or 0.0) for si, u in zip(s, uppers))
        v1_plus = float(cert.V1_0) - at_now + at_most
        d_s = math.sqrt(max(v1_plus, 0.0) / float(cert.min_inertia_lower_bound))
    if "initial.eta_tilde" in over:
        region = over["initial.eta_tilde"]
        rho = _sup_norm(region, np.zeros(region.shape))
        lo, hi = observer_blocks(sc)
        if not (lo > 0 and np.isfinite(hi)):
            return nan
        d_v = float(cert.F_norm) * rho * math.sqrt(hi / lo)
    T, lam, n = float(cert.target_min_distance), float(cert.lambda_min_bff), int(cert.n)
    c = math.sqrt(2.0) if f.n_followers >= 2 else 1.0
    ratio = (d_s + d_v) / lam if lam > 0 else math.inf
    return {
        "q_tilde0_max": q_max,
        "D_bar_max": d_s + d_v,
        "paper_bound": T - math.sqrt(n) * (q_max + ratio),
        "sharp_bound": T - c * max(q_max, ratio),
    }


def conservativeness(
    sc: Scenario,
    family: Sequence[Mapping[str, Any]] | Mapping[Any, Mapping[str, Any]],
    budget: int = 256,
    seed: int = 0,
    client: Any = None,
    t_final: float | None = None,
    dt: float | None = None,
    sample_every: int | None = None,
):
    """Certified, falsified and sampled least distances over a family of initial sets.

    Parameters
    ----------
    sc : Scenario
        The scenario every set varies.
    family : list of dict, or dict of label -> dict
        Each member an ``over`` of :func:`~bearingrs.falsify` (e.g.
        ``{"initial.follower_positions": br.sets.Box(-r, r, around="target")}`` for a
        range of ``r``).
    budget : int
        Runs of the search and of the random sampling, each, per member.
    seed, client, t_final, dt, sample_every
        As for :func:`~bearingrs.falsify` (the same seed for every member).

    Returns
    -------
    pandas.DataFrame
        One row per member: ``member`` (its label or index), ``q_tilde0_max`` and
        ``D_bar_max`` (their suprema over the set), ``paper_bound`` and ``sharp_bound``
        (the least distances the two forms guarantee for every state of the set, from those
        suprema; NaN where the premises fail or a set is of a field other than
        ``initial.follower_positions`` and ``initial.eta_tilde``), ``certified`` (the larger),
        ``falsified`` (the least distance CMA-ES found), ``sampled`` (the least of uniform
        random sampling), ``gap`` (``min(falsified, sampled) - certified``: the true worst
        case lies in ``[certified, certified + gap]``). A run below its own certified bound
        raises :class:`~bearingrs.errors.CertificateViolated`.
    """
    if not isinstance(sc, Scenario):
        raise InvalidInput(f"sc: {type(sc).__name__}; expected a Scenario")
    if isinstance(family, Mapping):
        labels, members = list(family), list(family.values())
    elif isinstance(family, Sequence) and not isinstance(family, (str, bytes)):
        labels, members = list(range(len(family))), list(family)
    else:
        raise InvalidInput(f"family: {type(family).__name__}; expected a list of dicts of sets")
    if not members:
        raise InvalidInput("family: empty; expected at least one set")
    integer("budget", budget, 1)
    integer("seed", seed, 0, 2**63 - 1)
    _check_client(client)
    for label, over in zip(labels, members):
        try:
            _check_over(sc, over)
        except InvalidInput as exc:
            raise InvalidInput(f"family[{label!r}]: {exc}") from None
    from .falsification import _pandas

    pd = _pandas()
    rows = []
    options = dict(budget=budget, seed=seed, client=client, t_final=t_final, dt=dt)
    options["sample_every"] = sample_every
    for label, over in zip(labels, members):
        bounds = set_bounds(sc, over)
        found = falsify(sc, over, method="cma", **options).value
        sampled = falsify(sc, over, method="random", **options).value
        both = [bounds["paper_bound"], bounds["sharp_bound"]]
        certified = max(both) if all(np.isfinite(both)) else float("nan")
        rows.append(
            {
                "member": label,
                **bounds,
                "certified": float(certified),
                "falsified": found,
                "sampled": sampled,
                "gap": min(found, sampled) - float(certified),
            }
        )
    return pd.DataFrame(rows)
