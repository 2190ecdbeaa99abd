"""CMA-ES against SciPy's differential evolution and uniform random sampling on the
closed-form worst case of tests/test_falsify.py (two followers, a 4-D box of offsets whose
least distance is sqrt(3.13)), at equal budgets, over several seeds.

    python benches/falsify_methods.py [--budgets 200 400 1000 2000] [--seeds 5]

Methods: ``cma`` (population 8), ``de`` (differential evolution with 8 members a
generation), ``de15`` (SciPy's default population, 60 members a generation), ``random``.
Each method evaluates a population at a time as one ensemble: CMA-ES and random sampling
through :func:`bearingrs.falsify`, differential evolution through
``scipy.optimize.differential_evolution(..., vectorized=True, polish=False)`` on the same
unit-cube map (:class:`bearingrs.sets.Box`) and the same ensemble call. Prints, per method
and budget, the median and worst relative error of the least distance found and the runs it
took.
"""

from __future__ import annotations

import argparse
import pathlib
import statistics
import sys

import numpy as np

import bearingrs as br
from bearingrs import _falsify_eval

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from test_falsify import BOX, OVER, two_pairs, worst_distance  # noqa: E402


def de_value(budget: int, seed: int, popsize: int) -> tuple[float, int]:
    """Differential evolution's least distance after about ``budget`` runs, ``4 popsize``
    members a generation."""
    from scipy.optimize import differential_evolution

    from bearingrs import scenario_file
    from bearingrs._campaign_plan import _plain

    sc = two_pairs()
    doc = _plain(scenario_file.to_document(sc))
    box = BOX.shaped((2, 2))
    target = sc.formation.target(sc.initial.leader_positions)[sc.formation.followers]
    run = (sc.settings.t_final, sc.settings.dt, sc.settings.sample_every)
    count = [0]

    def objective(u: np.ndarray) -> np.ndarray:
        points = np.atleast_2d(u.T)
        count[0] += len(points)
        overrides = [
            {"initial.follower_positions": (target + box.from_unit(p[None])[0]).tolist()}
            for p in points
        ]
        return np.asarray(
            _falsify_eval.evaluate_members(overrides, doc, run, 1.0, False)["min_distance"]
        )

    members = popsize * 4
    maxiter = max(1, budget // members - 1)  # the initial population is a generation too
    result = differential_evolution(
        objective,
        [(0.0, 1.0)] * 4,
        popsize=popsize,
        maxiter=maxiter,
        tol=0.0,
        atol=0.0,
        polish=False,
        vectorized=True,
        updating="deferred",
        seed=seed,
        init="random",
    )
    return float(result.fun), count[0]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budgets", type=int, nargs="+", default=[200, 400, 1000, 2000])
    parser.add_argument("--seeds", type=int, default=5)
    args = parser.parse_args(argv)
    exact = worst_distance()
    print("| method | budget | runs | median rel. error | worst rel. error |")
    print("|---|---|---|---|---|")
    for budget in args.budgets:
        for method in ("cma", "de", "de15", "random"):
            errors, runs = [], []
            for seed in range(args.seeds):
                if method.startswith("de"):
                    # popsize 2: 8 members a generation, CMA-ES's population; 15: SciPy's default
                    value, n = de_value(budget, seed, 15 if method == "de15" else 2)
                else:
                    out = br.falsify(two_pairs(), OVER, budget=budget, seed=seed, method=method)
                    value, n = out.value, out.evaluations
                errors.append((value - exact) / exact)
                runs.append(n)
            print(
                f"| {method} | {budget} | {max(runs)} | {statistics.median(errors):.2e} | "
                f"{max(errors):.2e} |"
            )


if __name__ == "__main__":
    main()
