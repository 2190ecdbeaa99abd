"""What communication costs (docs/communication.md), as ratios.

    python benches/communication.py                      # the modes against the ideal run
    python benches/communication.py --builds OLD NEW     # the ideal step of two builds

The first form times, in one process and in interleaved rounds, the RK4 step of the seed
example and of a planar lattice with each communication mode, against the ideal run, and
the engine against the NumPy reference on one mode. The second runs the ideal seed-example
step of two installed builds (folders holding a ``bearingrs`` package, put first on
``PYTHONPATH``) in alternating subprocesses: the cost of the ideal case before and after a
change. Use release builds (``pip install .``, not the editable development install).
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import time

import bearingrs as br
from bearingrs import reference

DT = 1e-3
ROUNDS = int(os.environ.get("ROUNDS", "5"))


def per_step(run, short: int, long: int) -> float:
    """Seconds per step: (t(long) - t(short)) / (long - short), set-up cancelling."""
    t0 = time.perf_counter()
    run(short)
    t1 = time.perf_counter()
    run(long)
    t2 = time.perf_counter()
    return max((t2 - t1) - (t1 - t0), 1e-12) / (long - short)


def engine(sc: br.Scenario, comm=None):
    linked = sc if comm is None else sc.replace(communication=comm)
    return lambda k: linked.simulate(k * DT, DT, k, progress=False)


def spread(values: list[float]) -> str:
    return (
        f"{statistics.median(values):.3g} ({min(values):.3g} to {max(values):.3g}, "
        f"{len(values)} rounds)"
    )


def communication_modes() -> dict[str, br.Communication]:
    # made when used: the --step subprocess may run a build without br.Communication
    return {
        "Communication() (ideal)": br.Communication(),
        "sampled, period 5 dt": br.Communication(period=5 * DT),
        "continuous delay 3 dt": br.Communication(delay=3 * DT),
        "sampled + delay + loss + noise": br.Communication(
            period=2 * DT, delay=4 * DT, loss=0.2, position_noise=0.01, velocity_noise=0.01, seed=1
        ),
    }


def modes(name: str, sc: br.Scenario, short: int, long: int) -> None:
    runs = {"no communication": engine(sc, None)}
    runs |= {k: engine(sc, c) for k, c in communication_modes().items()}
    times: dict[str, list[float]] = {k: [] for k in runs}
    for _ in range(ROUNDS):
        for k, run in runs.items():  # interleaved: a busy spell hits every row alike
            times[k].append(per_step(run, short, long))
    base = statistics.median(times["no communication"])
    print(f"\n{name}: RK4 step, seconds (median, range) and ratio to no communication")
    for k, v in times.items():
        print(f"  {k:34s} {spread(v)}   x{statistics.median(v) / base:.2f}")


def against_reference(sc: br.Scenario, short: int, long: int) -> None:
    kwargs = dict(period=5 * DT, delay=5 * DT, loss=0.2, position_noise=0.01, seed=1)
    ours = engine(sc, br.Communication(**kwargs))
    args = reference.scenario_arguments(sc)

    def theirs(k):
        reference.simulate_communicating(**args, t_final=k * DT, dt=DT, sample_every=k, **kwargs)

    a, b = [], []
    for _ in range(ROUNDS):
        a.append(per_step(ours, short * 10, long * 10))
        b.append(per_step(theirs, short, long))
    ratio = [y / x for x, y in zip(a, b)]
    print(f"\nengine against the NumPy reference, {kwargs} (seed example)")
    print(f"  engine    {spread(a)} s/step\n  reference {spread(b)} s/step")
    low, high = min(ratio), max(ratio)
    print(f"  the reference takes x{statistics.median(ratio):.0f} ({low:.0f} to {high:.0f})")


def ideal_step() -> None:
    """One round of the ideal seed-example step (the ``--step`` subprocess)."""
    run = engine(br.scenarios.seed_example(), None)
    run(1000)  # warm
    print(json.dumps({"step": per_step(run, 20_000, 220_000), "file": br.__file__}))


def builds(old: str, new: str) -> None:
    times: dict[str, list[float]] = {old: [], new: []}
    files = {}
    for _ in range(ROUNDS):
        for build in (old, new):
            env = dict(os.environ, PYTHONPATH=build)
            out = subprocess.run(
                [sys.executable, __file__, "--step"], env=env, capture_output=True, text=True
            )
            if out.returncode:
                raise SystemExit(out.stderr)
            got = json.loads(out.stdout.splitlines()[-1])
            times[build].append(got["step"])
            files[build] = got["file"]
    print("the ideal seed-example RK4 step of two builds, seconds (median, range)")
    for build in (old, new):
        print(f"  {files[build]}: {spread(times[build])}")
    ratio = [b / a for a, b in zip(times[old], times[new])]
    print(f"  new / old: x{statistics.median(ratio):.3f} ({min(ratio):.3f} to {max(ratio):.3f})")


def main() -> None:
    if sys.argv[1:2] == ["--step"]:
        ideal_step()
        return
    if sys.argv[1:2] == ["--builds"]:
        builds(sys.argv[2], sys.argv[3])
        return
    modes("seed example (6 agents)", br.scenarios.seed_example(), 2_000, 12_000)
    modes("planar lattice 30 x 30", br.scenarios.planar_lattice(30, 30), 20, 120)
    against_reference(br.scenarios.seed_example(), 200, 1200)


if __name__ == "__main__":
    main()
