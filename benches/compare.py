"""Times the Rust engine against the project's NumPy reference on the same scenarios, in one
process, and prints the ratio tables: the fixed cost of a call, ensembles of the seed example
against the NumPy reference batched over members (and jax when installed), and the cost per
RK4 step.

    python benches/compare.py            # n = 6, 10^3, 10^4, 10^5; 10^3 and 10^4 members
    python benches/compare.py --quick    # n = 6, 10^3; 10^3 members

Per-step costs leave the set-up (Riccati, target, V2's eigenbasis) out: the Rust engine is
timed between its own progress reports, the NumPy reference by the difference of two runs
with different step counts. The closed loop is the seed's (printed model, seed leader
system) on braced lattices with a leader per 4 x 4 block, the problem `cargo bench`
measures; each lattice's lambda_min(B_ff) is printed as it is built.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))

import ensemble_peers  # noqa: E402

import bearingrs as br  # noqa: E402

from conftest import reference_run  # noqa: E402

DT = 1e-5  # small enough for the stiff printed model at every size


def per_step(run, steps_a: int, steps_b: int, repeats: int = 3) -> float:
    """Seconds per RK4 step: (t(b) - t(a)) / (b - a) with each run length's best time over
    the repeats (a minimum of differences would pick the repeat where a pause on a shared
    machine lengthened the short run)."""
    best_a = best_b = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        run(steps_a)
        t1 = time.perf_counter()
        run(steps_b)
        t2 = time.perf_counter()
        best_a, best_b = min(best_a, t1 - t0), min(best_b, t2 - t1)
    return max((best_b - best_a) / (steps_b - steps_a), 1e-12)


def rust_per_step(sc: br.Scenario, steps: int, repeats: int = 3) -> float:
    """Seconds per RK4 step of the Rust engine, timed between its own progress reports
    (the first comes after set-up, the last after the final step), so that neither the
    set-up (Riccati, the sparse target solve) nor its run-to-run noise enters the rate."""
    best = float("inf")
    for _ in range(repeats):
        marks: list[tuple[int, float]] = []
        sc.simulate(
            steps * DT,
            DT,
            steps,
            progress=lambda step, total, marks=marks: marks.append((step, time.perf_counter())),
        )
        (s0, t0), (s1, t1) = marks[0], marks[-1]
        if s1 > s0:
            best = min(best, (t1 - t0) / (s1 - s0))
    return max(best, 1e-12)


def measure(name: str, sc: br.Scenario, rust_steps: int, ref_steps: tuple[int, int]):
    nf = sc.formation.n_followers

    def ref(k):
        reference_run(sc, k * DT, DT, max(k, 1))

    tr = rust_per_step(sc, rust_steps)
    tn = per_step(ref, *ref_steps, repeats=3)
    return {
        "case": name,
        "n": sc.formation.n,
        "followers": nf,
        "rust_ms": 1e3 * tr,
        "numpy_ms": 1e3 * tn,
        "rust_rate": nf / tr,
        "numpy_rate": nf / tn,
        "ratio": tn / tr,
    }


def spread(times: list[float]) -> str:
    """min / median / max of repeated timings."""
    t = sorted(times)
    return f"{t[0]:.4g} / {t[len(t) // 2]:.4g} / {t[-1]:.4g}"


def fixed_costs(sizes: list[tuple[int, int]], repeats: int = 3) -> None:
    """The whole call a user makes for a run of one step: on a scenario new to the engine
    (set-up: Riccati, target, the buffers) and on one already run (the set-up kept with the
    scenario), repeats interleaved over fresh scenario objects."""
    print("\nfixed cost of a call (simulate of one step; seconds, min / median / max)")
    header = f"{'case':<18}{'n':>9}   {'first call':<32}{'later call':<32}"
    print(header)
    print("-" * len(header))
    cases = [("seed example", br.scenarios.seed_example)]
    cases += [
        (
            f"lattice {nx}x{ny}",
            lambda nx=nx, ny=ny: br.scenarios.planar_lattice(
                nx, ny, leader_spacing=br.scenarios.BENCH_LEADER_SPACING
            ),
        )
        for nx, ny in sizes
    ]
    for name, make in cases:
        first, later = [], []
        for _ in range(repeats):
            sc = make()
            t0 = time.perf_counter()
            sc.simulate(DT, DT, 1, progress=False)
            t1 = time.perf_counter()
            sc.simulate(DT, DT, 1, progress=False)
            t2 = time.perf_counter()
            first.append(t1 - t0)
            later.append(t2 - t1)
        print(f"{name:<18}{sc.formation.n:>9}   {spread(first):<32}{spread(later):<32}")
        sys.stdout.flush()


def ensembles(
    counts: list[int], t_final: float = 1.0, dt: float = 1e-3, every: int = 100, repeats: int = 3
) -> None:
    """Ensembles of the seed example, metrics only: the whole call (set-up, members, run)
    of the Rust engine and of the peers, repeats interleaved."""
    sc = br.scenarios.seed_example()
    nf = sc.formation.n_followers
    steps = round(t_final / dt)
    peers = ["numpy", *(["jax"] if ensemble_peers.available() else [])]
    print(
        f"\nensembles of the seed example ({steps} steps, a sample every {every}, metrics only; "
        "follower-steps per second of the whole call, median; seconds min / median / max)"
    )
    header = f"{'engine':<8}{'members':>9}   {'seconds':<32}{'fs/s':>10}{'ratio':>8}"
    print(header)
    print("-" * len(header))
    for count in counts:
        positions = ensemble_peers.draw_members(sc, count)
        initials = [sc.initial.replace(follower_positions=p) for p in positions]
        times: dict[str, list[float]] = {"rust": [], **{p: [] for p in peers}}
        compile_s = None
        for _ in range(repeats):
            t0 = time.perf_counter()
            sc.simulate_ensemble(
                initials,
                t_final=t_final,
                dt=dt,
                sample_every=every,
                metrics_only=True,
                progress=False,
            )
            times["rust"].append(time.perf_counter() - t0)
            rep = ensemble_peers.time_peers(
                sc, initials, t_final, dt, sample_every=every, repeats=1, peers=peers
            )
            for p in peers:
                times[p].append(rep[p]["call"][1])
                # compiled once per shape: the first repeat's is the cost
                if rep[p].get("compile") is not None:
                    compile_s = max(compile_s or 0.0, rep[p]["compile"])
        work = count * nf * steps
        rust = sorted(times["rust"])[repeats // 2]
        for engine, ts in times.items():
            med = sorted(ts)[repeats // 2]
            print(f"{engine:<8}{count:>9}   {spread(ts):<32}{work / med:>10.3g}{med / rust:>8.1f}")
        if compile_s is not None:
            print(f"(jax compiled in {compile_s:.2f} s, left out of its calls)")
        sys.stdout.flush()
    print("ratio = the engine's time / rust's")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="only n = 6 and 10^3")
    parser.add_argument("--skip-steps", action="store_true", help="leave out the per-step rows")
    args = parser.parse_args()
    # Rust runs of 10^8 agent-steps on the lattices: the progress reports that time them
    # come at most ten times a second, so a run must span many of them
    cases = [("seed example", br.scenarios.seed_example(), 600_000, (20, 1020))]
    sizes = [(32, 32)] if args.quick else [(32, 32), (100, 100), (317, 316)]
    for nx, ny in sizes:
        n = nx * ny
        rust = max(40, 100_000_000 // n)
        ref = (1, 1 + max(5, 10_000_000 // n))
        sc = br.scenarios.planar_lattice(nx, ny, leader_spacing=br.scenarios.BENCH_LEADER_SPACING)
        t = time.perf_counter()
        lam = sc.formation.lambda_min_bearing_ff()
        print(f"lattice {nx}x{ny}: lambda_min(B_ff) = {lam:.4g} ({time.perf_counter() - t:.2f} s)")
        cases.append((f"lattice {nx}x{ny}", sc, rust, ref))
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, numpy {np.__version__}, "
        f"bearingrs {br.__version__}"
    )
    header = (
        f"{'case':<18}{'n':>9}{'rust ms/step':>14}{'numpy ms/step':>15}"
        f"{'rust fs/s':>12}{'numpy fs/s':>12}{'ratio':>8}"
    )
    fixed_costs(sizes)
    ensembles([1000] if args.quick else [1000, 10_000])
    if args.skip_steps:
        return 0
    print("\ncost per RK4 step")
    print(header)
    print("-" * len(header))
    for name, sc, rs, ns in cases:
        r = measure(name, sc, rs, ns)
        print(
            f"{r['case']:<18}{r['n']:>9}{r['rust_ms']:>14.4f}{r['numpy_ms']:>15.3f}"
            f"{r['rust_rate']:>12.3g}{r['numpy_rate']:>12.3g}{r['ratio']:>8.1f}"
        )
        sys.stdout.flush()
    print("fs/s = follower-steps per second; ratio = numpy time / rust time")
    return 0


if __name__ == "__main__":
    sys.exit(main())
