"""Wall time each integrator needs to reach a given accuracy of the followers' final
positions, side by side: the Rust engine's RK4 and dopri5, and SciPy's solve_ivp (RK45,
DOP853, LSODA) on the NumPy reference's right-hand side.

    python benches/accuracy.py                  # seed example over 60 s, 100 x 100 lattice over 1 s
    python benches/accuracy.py --quick          # seed over 10 s, 32 x 32 lattice over 0.5 s
    python benches/accuracy.py --cases seed     # one case

The error of a run is max_i |q_i(T) - q_ref_i(T)| / max_i |q_ref_i(T)| over the followers
(the largest position error relative to the largest position). The reference is dopri5 at
rtol 1e-13 when the engine has it, else RK4 at a step far below any searched one; a second,
finer run checks it and the difference of the two is printed. Each method's setting is
searched from loose to tight (RK4: dt = T / N over N growing by 2^(1/4); tolerances over
half-decades with atol = rtol * 1e-3) and the loosest setting meeting a target is the first
that meets it with the next setting meeting it too (so that an error passing through zero
does not count). The chosen settings are then timed in interleaved rounds: the whole call a
user makes, set-up included (a fresh Scenario for the engine, so that no set-up is kept
from an earlier run; the reference's closed loop built inside the timing for SciPy).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from dataclasses import dataclass

import numpy as np

import bearingrs as br
from bearingrs import reference

TARGETS = (1e-6, 1e-9)
ATOL_PER_RTOL = 1e-3  # atol = rtol * 1e-3: positions are 10^2, estimates 10^0
RTOLS = [10.0 ** (-k / 2) for k in range(4, 27)]  # 1e-2 ... 1e-13 by half-decades
RK4_GROWTH = 2.0**0.25
SCIPY_METHODS = ("RK45", "DOP853", "LSODA")
# LSODA allocates a dense N x N Jacobian of the N-component state up front and factors it
# (unblocked LINPACK, N^3 / 3 flops) whenever it finds the problem stiff, as the lattices
# are: gigabytes and minutes a factorisation from N = 10^4 on; it is run only up to this N
LSODA_MAX_STATE = 4000


class OverCap(Exception):
    """A SciPy run that passed its wall-time cap."""


@dataclass
class Case:
    name: str
    scenario: br.Scenario
    t_final: float
    rk4_reference_dt: float
    state_size: int = 0
    reference_q: np.ndarray | None = None
    scale: float = 1.0


@dataclass
class Attempt:
    method: str
    setting: float  # dt for RK4, rtol otherwise
    error: float  # inf when the run diverged, failed or passed the cap
    seconds: float
    detail: str = ""


def make_cases(quick: bool, names: list[str]) -> list[Case]:
    cases = []
    if "seed" in names:
        t = 10.0 if quick else 60.0
        cases.append(Case(f"seed example, {t:g} s", br.scenarios.seed_example(), t, 1.5625e-4))
    if "lattice" in names:
        nx = 32 if quick else 100
        t = 0.5 if quick else 1.0
        sc = br.scenarios.planar_lattice(nx, nx, leader_spacing=br.scenarios.BENCH_LEADER_SPACING)
        cases.append(Case(f"lattice {nx}x{nx} (n={sc.formation.n}), {t:g} s", sc, t, 1.25e-4))
    return cases


# ----------------------------------------------------------------------------------------------
# One run of each kind: the whole call, its final follower positions
# ----------------------------------------------------------------------------------------------
def rust_run(case: Case, method: str, setting: float):
    """``(follower positions at T, seconds, detail)`` of one call of ``br.simulate`` on a
    fresh copy of the scenario; ``None`` positions if the run diverged."""
    sc = case.scenario.replace()
    T = case.t_final
    if method == "rk4":
        steps = round(T / setting)
        call = {"dt": T / steps, "sample_every": steps}
    else:
        # dt is the largest step dopri5 may take; one sample every 10^9 steps keeps the last
        call = {
            "dt": T,
            "sample_every": 10**9,
            "method": "dopri5",
            "rtol": setting,
            "atol": setting * ATOL_PER_RTOL,
        }
    t0 = time.perf_counter()
    try:
        res = br.simulate(sc, T, progress=False, **call)
    except br.SimulationDiverged:
        return None, time.perf_counter() - t0, "diverged"
    seconds = time.perf_counter() - t0
    if abs(res.t[-1] - T) > 1e-9 * T:
        raise RuntimeError(f"{method} at {setting:g} ended at t = {res.t[-1]!r}, not {T!r}")
    if method == "rk4":
        detail = f"{4 * call['sample_every']} rhs"  # four stages a step
    else:
        stats = getattr(res, "stats", None)
        detail = f"{stats['rhs_evaluations']} rhs" if stats else ""
    return res.q[-1][sc.formation.followers], seconds, detail


def scipy_run(case: Case, method: str, rtol: float, cap: float):
    """``(follower positions at T, seconds, detail)`` of ``solve_ivp`` on the reference's
    closed loop, built inside the timing; ``None`` positions on failure or past ``cap``."""
    from scipy.integrate import solve_ivp

    t0 = time.perf_counter()
    deadline = t0 + cap
    loop = reference.closed_loop(**reference.scenario_arguments(case.scenario))
    rhs = loop.rhs

    def capped(t, y):
        # checked at every evaluation: solve_ivp has no time limit of its own
        if time.perf_counter() > deadline:
            raise OverCap
        return rhs(t, y)

    try:
        sol = solve_ivp(
            capped,
            (0.0, case.t_final),
            loop.y0,
            method=method,
            rtol=rtol,
            atol=rtol * ATOL_PER_RTOL,
            t_eval=[case.t_final],  # keep the final state only (10^5 doubles a step at 10^4)
        )
    except OverCap:
        return None, time.perf_counter() - t0, f"> {cap:g} s"
    seconds = time.perf_counter() - t0
    if not sol.success or sol.y.shape[1] == 0:
        return None, seconds, f"failed: {sol.message}"
    return loop.follower_positions(sol.y[:, -1]), seconds, f"{sol.nfev} rhs"


def error(case: Case, q) -> float:
    if q is None or not np.all(np.isfinite(q)):
        return np.inf
    return float(np.max(np.linalg.norm(q - case.reference_q, axis=1)) / case.scale)


# ----------------------------------------------------------------------------------------------
# Reference, searches, timed rounds
# ----------------------------------------------------------------------------------------------
def dopri5_refusal(case: Case) -> str | None:
    """Why the installed engine cannot run dopri5, or None if it can."""
    try:
        br.simulate(
            case.scenario.replace(),
            1e-3,
            1e-3,
            1,
            progress=False,
            method="dopri5",
            rtol=1e-6,
            atol=1e-9,
        )
    except (TypeError, ValueError) as exc:  # no method= at all, or dopri5 not among them
        return f"{type(exc).__name__}: {exc}"
    return None


def set_reference(case: Case, dopri5: bool) -> None:
    """The reference's final positions and scale; prints its check by a finer run."""
    rk4 = [("rk4", case.rk4_reference_dt), ("rk4", case.rk4_reference_dt / 2)]
    # rtol 1e-14 is near the limit of double precision; should dopri5 refuse it, RK4's
    # reference checks dopri5's instead
    candidates = (
        [[("dopri5", 1e-13)], [("dopri5", 1e-14), rk4[0]]] if dopri5 else [[r] for r in rk4]
    )
    runs, out = [], []
    for options in candidates:
        for method, setting in options:
            try:
                q, seconds, _ = rust_run(case, method, setting)
            except (br.NumericalError, ValueError) as exc:
                print(f"  {method} at {setting:g} refused for the reference: {exc}")
                continue
            if q is not None:
                runs.append((method, setting))
                out.append((q, seconds))
                break
        else:
            raise RuntimeError(f"{case.name}: no reference run among {options} succeeded")
    (q, _), (q_check, _) = out
    case.reference_q, case.scale = q, float(np.max(np.linalg.norm(q, axis=1)))
    diff = float(np.max(np.linalg.norm(q - q_check, axis=1)) / case.scale)
    what = " and ".join(
        f"{m} {'dt' if m == 'rk4' else 'rtol'} {s:.4g} ({t:.2f} s)"
        for (m, s), (_, t) in zip(runs, out)
    )
    print(f"{case.name}: reference {what}; relative difference {diff:.2e}, scale {case.scale:.4g}")
    if diff > 1e-2 * min(TARGETS):
        # RK4's rounding error grows with its step count: a finer reference is not always closer
        print(
            f"  note: the reference's check differs by {diff / min(TARGETS):.1%} of the target "
            f"{min(TARGETS):g}; an error that close to the target is uncertain"
        )


def met(attempts: list[Attempt], target: float) -> Attempt | None:
    """The loosest attempt meeting ``target`` whose next tighter attempt meets it too (the
    last attempt may stand alone only if it is the end of the search)."""
    for i, a in enumerate(attempts):
        if a.error <= target and (i + 1 == len(attempts) or attempts[i + 1].error <= target):
            return a
    return None


def search(case: Case, method: str, run, settings, cap: float) -> list[Attempt]:
    """Attempts from loose to tight until two in a row meet the tightest target, two in a
    row pass the cap, or the settings end. A failed run or a single capped one does not
    end the search: at loose tolerances SciPy's step controller can hunt at the stability
    boundary (or give up), and a tighter tolerance is then much faster."""
    attempts: list[Attempt] = []
    for setting in settings:
        q, seconds, detail = run(setting)
        attempts.append(Attempt(method, setting, error(case, q), seconds, detail))
        a = attempts[-1]
        shown = "dt" if method == "rk4" else "rtol"
        print(
            f"  {method:<7}{shown} {setting:<10.4g}error {a.error:<10.3g}{seconds:8.3f} s  {detail}"
        )
        sys.stdout.flush()
        if len(attempts) >= 2 and all(x.error <= min(TARGETS) for x in attempts[-2:]):
            break
        if len(attempts) >= 2 and all(x.detail.startswith(">") for x in attempts[-2:]):
            break
    return attempts


def rk4_steps(case: Case) -> list[float]:
    """dt = T / N, N from T / 0.02 (beyond both cases' stable step) growing by 2^(1/4)."""
    n, out = case.t_final / 0.02, []
    while case.t_final / n > 2 * case.rk4_reference_dt:
        out.append(case.t_final / max(1, round(n)))
        n *= RK4_GROWTH
    return out


def run_case(case: Case, dopri5: bool, cap: float, rounds: int) -> list[dict]:
    print(f"\n{case.name}: searching (state of {case.state_size} components)")
    found: dict[str, list[Attempt]] = {
        "rk4": search(case, "rk4", lambda s: rust_run(case, "rk4", s), rk4_steps(case), cap)
    }
    if dopri5:
        found["dopri5"] = search(case, "dopri5", lambda s: rust_run(case, "dopri5", s), RTOLS, cap)
    skipped = {}
    for m in SCIPY_METHODS:
        if m == "LSODA" and case.state_size > LSODA_MAX_STATE:
            gb = 8 * case.state_size**2 / 1e9
            skipped[m] = f"not run: dense {case.state_size}^2 Jacobian ({gb:.3g} GB)"
            continue
        found[m] = search(case, m, lambda s, m=m: scipy_run(case, m, s, cap), RTOLS, cap)

    # the settings to time: per target, each method's loosest meeting it
    chosen: dict[tuple[float, str], Attempt | None] = {}
    for target in TARGETS:
        for m, attempts in found.items():
            chosen[target, m] = met(attempts, target)
    timed = {(a.method, a.setting): a for a in chosen.values() if a is not None}
    times: dict[tuple[str, float], list[float]] = {k: [] for k in timed}
    keys = list(timed)
    for r in range(rounds):
        print(f"  round {r + 1} of {rounds}")
        # the order turns each round, so that no method always follows the same one
        for method, setting in keys[r % max(1, len(keys)) :] + keys[: r % max(1, len(keys))]:
            if method in ("rk4", "dopri5"):
                q, seconds, _ = rust_run(case, method, setting)
            else:
                q, seconds, _ = scipy_run(case, method, setting, cap)
                if q is None:
                    seconds = np.inf
            times[method, setting].append(seconds)

    rows = []
    for target in TARGETS:
        for m in ["rk4", "dopri5", *SCIPY_METHODS]:
            if m in skipped:
                rows.append({"case": case.name, "target": target, "method": m, "note": skipped[m]})
                continue
            if m not in found:
                continue
            a = chosen[target, m]
            if a is None:
                last = found[m][-1]
                why = last.detail if last.detail.startswith((">", "failed")) else "not reached"
                tight = f"{'dt' if m == 'rk4' else 'rtol'} {last.setting:.3g}"
                rows.append(
                    {"case": case.name, "target": target, "method": m, "note": f"{why} ({tight})"}
                )
                continue
            ts = times[a.method, a.setting]
            rows.append(
                {
                    "case": case.name,
                    "target": target,
                    "method": m,
                    "setting": ("dt " if m == "rk4" else "rtol ") + f"{a.setting:.4g}",
                    "error": a.error,
                    "detail": a.detail,
                    "median": statistics.median(ts),
                    "min": min(ts),
                    "max": max(ts),
                }
            )
    return rows


# ----------------------------------------------------------------------------------------------
# The table and the targets
# ----------------------------------------------------------------------------------------------
NAMES = {"rk4": "Rust RK4", "dopri5": "Rust dopri5", "RK45": "SciPy RK45"}


def table(rows: list[dict], cap: float) -> None:
    print(
        "\n| case | target | method | setting | error reached | rhs evaluations "
        "| wall time, s: median (min-max) | / best |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for (case, target), group in _by_case_target(rows):
        best = min((r["median"] for r in group if "median" in r), default=np.inf)
        for r in group:
            name = NAMES.get(r["method"], f"SciPy {r['method']}")
            if "median" not in r:
                slower = f"> {cap / best:.3g}" if r["note"].startswith(">") else ""
                print(f"| {case} | {target:g} | {name} | {r['note']} | | | | {slower} |")
                continue
            t = f"{r['median']:.4g} ({r['min']:.4g}-{r['max']:.4g})"
            print(
                f"| {case} | {target:g} | {name} | {r['setting']} | {r['error']:.2g} "
                f"| {r['detail'].replace(' rhs', '')} | {t} | {r['median'] / best:.3g} |"
            )


def _by_case_target(rows):
    seen: dict[tuple[str, float], list[dict]] = {}
    for r in rows:
        seen.setdefault((r["case"], r["target"]), []).append(r)
    return seen.items()


def verdicts(rows: list[dict], cap: float) -> None:
    """The project's two targets for dopri5, as far as this run measured them (the second
    is stated at 10^4 agents; a smaller lattice's line names its size)."""

    def median(case, target, method):
        for r in rows:
            if r["case"] == case and r["target"] == target and r["method"] == method:
                if "median" in r:
                    return r["median"]
                return np.inf if r["note"].startswith(">") else None
        return None

    print("\nperformance targets:")
    for case in dict.fromkeys(r["case"] for r in rows):
        if case.startswith("seed"):
            rk4, dp = median(case, 1e-6, "rk4"), median(case, 1e-6, "dopri5")
            what = f"- {case}: dopri5 to 1e-6 in <= 1/3 of RK4's time"
            if rk4 is None or dp is None:
                print(f"{what}: not measured")
            else:
                print(f"{what}: {'met' if dp <= rk4 / 3 else 'not met'} ({dp / rk4:.3g} of it)")
            continue
        for target in TARGETS:
            scipy = [median(case, target, m) for m in SCIPY_METHODS]
            scipy = [s for s in scipy if s is not None]
            for m in ("rk4", "dopri5"):
                what = f"- {case}, {target:g}: {m} >= 30x faster than SciPy's best"
                t = median(case, target, m)
                if t is None or t == np.inf or not scipy:
                    print(f"{what}: not measured")
                    continue
                if min(scipy) == np.inf:  # every SciPy method passed the cap
                    ok = "met" if cap / t >= 30 else "not known"
                    print(f"{what}: {ok} (> {cap / t:.3g}x)")
                    continue
                ratio = min(scipy) / t
                print(f"{what}: {'met' if ratio >= 30 else 'not met'} ({ratio:.3g}x)")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="seed over 10 s, 32 x 32 lattice")
    parser.add_argument("--cases", default="seed,lattice", help="comma-separated: seed,lattice")
    parser.add_argument("--rounds", type=int, default=3, help="timed rounds (default 3)")
    parser.add_argument("--cap", type=float, help="seconds a SciPy run may take (120; quick 20)")
    args = parser.parse_args()
    cap = args.cap if args.cap is not None else (20.0 if args.quick else 120.0)
    names = [c.strip() for c in args.cases.split(",") if c.strip()]
    unknown = sorted(set(names) - {"seed", "lattice"})
    if unknown:
        parser.error(f"--cases: unknown {unknown}; expected seed and/or lattice")
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, numpy {np.__version__}, "
        f"bearingrs {br.__version__}; {time.strftime('%Y-%m-%d %H:%M')}"
    )
    cases = make_cases(args.quick, names)
    refusal = dopri5_refusal(cases[0])
    if refusal:
        print(f"dopri5 left out: this build's simulate refused method='dopri5' ({refusal})")
    rows = []
    for case in cases:
        case.state_size = reference.closed_loop(
            **reference.scenario_arguments(case.scenario)
        ).y0.size
        set_reference(case, refusal is None)
        rows += run_case(case, refusal is None, cap, args.rounds)
    table(rows, cap)
    print(
        f"error = max_i |q_i(T) - q_ref_i(T)| / max_i |q_ref_i(T)| over followers; "
        f"atol = rtol * {ATOL_PER_RTOL:g}; SciPy runs capped at {cap:g} s"
    )
    verdicts(rows, cap)
    return 0


if __name__ == "__main__":
    sys.exit(main())
