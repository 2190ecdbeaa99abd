"""The searches of :func:`bearingrs.falsify` over the unit cube: CMA-ES (the ``cma``
package) with restarts, and uniform random sampling, both one population a generation.

CMA-ES draws its samples from the search's own generator (the ``randn`` option, with
``seed = nan`` so that it never seeds or reads NumPy's global state): a search is a function
of its seed and of the losses it is told, nothing else.
"""

from __future__ import annotations

import math
import warnings
from typing import Callable

import numpy as np
from numpy.typing import NDArray

from ._optional import optional

#: The search methods of :func:`bearingrs.falsify`.
METHODS = ("cma", "random")

#: CMA-ES's initial step, as a fraction of the unit cube's side.
SIGMA0 = 0.3

Evaluate = Callable[[NDArray[np.float64]], NDArray[np.float64]]


def default_population(dim: int) -> int:
    """CMA-ES's default population ``4 + floor(3 ln dim)``, at least 8 (a generation is one
    ensemble: a few more members cost little)."""
    return max(8, 4 + int(3 * math.log(max(dim, 1))))


def _require_cma():
    return optional(
        "cma",
        "method='cma' needs the cma package, an optional dependency: "
        "pip install 'bearingrs[falsify]' (or use method='random')",
    )


def _finite_losses(losses: NDArray[np.float64]) -> NDArray[np.float64]:
    """Losses an optimiser can rank: a failed member (NaN) ranks below every other."""
    out = np.array(losses, dtype=float)
    bad = ~np.isfinite(out)
    if bad.all():
        return np.zeros_like(out)
    if bad.any():
        good = out[~bad]
        out[bad] = good.max() + abs(good.max()) + 1.0
    return out


def random_search(
    dim: int, budget: int, population: int, rng: np.random.Generator, evaluate: Evaluate
) -> None:
    """``budget`` uniform points of the cube, ``population`` a generation."""
    done = 0
    while done < budget:
        m = min(population, budget - done)
        evaluate(rng.uniform(0.0, 1.0, (m, dim)))
        done += m


def cma_search(
    dim: int, budget: int, population: int, rng: np.random.Generator, evaluate: Evaluate
) -> None:
    """CMA-ES in the cube ``[0, 1]^dim`` (``cma``'s bound transform), from its centre with
    step :data:`SIGMA0`; whenever a run stops before the budget is spent (its own
    tolerances), a new one starts from a random point with twice the population (IPOP).
    The last generation is cut to the budget left."""
    cma = _require_cma()
    done = 0
    x0 = np.full(dim, 0.5)
    pop = population
    while done < budget:
        options = {
            "bounds": [0.0, 1.0],
            "popsize": pop,
            "seed": float("nan"),
            "randn": lambda lam, n: rng.standard_normal((lam, n)),
            "verbose": -9,
            "maxfevals": budget - done,
            "tolfun": 1e-13,
            "tolx": 1e-13,
        }
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", module=r"cma(\..*)?$")
            es = cma.CMAEvolutionStrategy(x0, SIGMA0, options)
            while done < budget and not es.stop():
                asked = es.ask()
                points = np.clip(np.asarray(asked, dtype=float), 0.0, 1.0)
                m = min(len(points), budget - done)
                losses = evaluate(points[:m])
                done += m
                if m < len(points):
                    break
                es.tell(asked, list(_finite_losses(losses)))
        x0 = rng.uniform(0.0, 1.0, dim)
        pop *= 2
