"""Campaign files under stress: two processes on one output, damaged lines, Ctrl-C and
SIGKILL in the middle of a sweep, campaigns too long to list, sizes at the 64-bit edges."""

from __future__ import annotations

import itertools
import json
import os
import pathlib
import signal
import subprocess
import sys
import tempfile
import textwrap
import time

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bearingrs as br
from bearingrs._campaign_stream import BATCH
from bearingrs.campaign import Campaign, execute, load_runs
from bearingrs.errors import CampaignBusy, InvalidFile

ROOT = pathlib.Path(__file__).resolve().parent.parent
SHORT = {"simulation.t_final": 1.0, "simulation.dt": 1e-3, "simulation.sample_every": 50}


def small(**kw) -> Campaign:
    """Six runs of a few milliseconds each: two observer gains, three draws."""
    args = dict(
        grid={"controller.observer_gain": [1.0, 2.0]},
        random={"initial.follower_positions": {"distribution": "uniform", "low": -2, "high": 2}},
        fixed=dict(SHORT),
        runs=3,
        seed=5,
        safety_distance=2.0,
    )
    args.update(kw)
    return Campaign(br.scenarios.seed_example_corrected(), **args)


def reproducible(frame: pd.DataFrame) -> pd.DataFrame:
    return frame.drop(columns=["wall_time"]).reset_index(drop=True)


# A child process running a campaign described by its arguments; SIGINT gets Python's
# handler back (a suite started as a background job inherits it ignored).
CHILD = textwrap.dedent(
    r"""
    import json, os, pathlib, signal, sys, threading, time
    signal.signal(signal.SIGINT, signal.default_int_handler)
    import bearingrs as br
    from bearingrs import _campaign_stream, campaign as cm
    out, runs, t_final, mode = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
    c = cm.Campaign(
        br.scenarios.seed_example_corrected(),
        random={"initial.follower_positions": {"distribution": "uniform", "low": -2, "high": 2}},
        fixed={"simulation.t_final": t_final, "simulation.dt": 1e-3,
               "simulation.sample_every": 1000},
        runs=runs, seed=9, safety_distance=2.0,
    )
    returned, lock = [], threading.Lock()
    real = _campaign_stream.run_tasks
    def tasks(*args, **kw):
        records = real(*args, **kw)
        with lock:
            returned.extend(record["key"] for record in records)
        return records
    _campaign_stream.run_tasks = tasks
    hold = pathlib.Path(out + ".hold")
    def progress(done, total):
        if done == 1:
            print("first", flush=True)
        while mode == "hold" and hold.exists():
            time.sleep(0.01)
    try:
        cm.execute(c, workers=2, out=out, progress=progress)
    except KeyboardInterrupt:
        with lock:
            print("interrupted", json.dumps(returned), flush=True)
        sys.exit(0)
    except br.errors.CampaignBusy as exc:
        print("busy", exc.path, flush=True)
        sys.exit(0)
    print("finished", flush=True)
    """
)


def child(out, runs, t_final, mode="run"):
    return subprocess.Popen(
        [sys.executable, "-c", CHILD, str(out), str(runs), str(t_final), mode],
        stdout=subprocess.PIPE,
        text=True,
    )


def finish(p, timeout=120):
    try:
        out, _ = p.communicate(timeout=timeout)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    return p.returncode, out


def the_same_campaign(runs, t_final) -> Campaign:
    return Campaign(
        br.scenarios.seed_example_corrected(),
        random={"initial.follower_positions": {"distribution": "uniform", "low": -2, "high": 2}},
        fixed={
            "simulation.t_final": t_final,
            "simulation.dt": 1e-3,
            "simulation.sample_every": 1000,
        },
        runs=runs,
        seed=9,
        safety_distance=2.0,
    )


def lines_of(path: pathlib.Path) -> list[dict]:
    text = path.read_text()
    assert text.endswith("\n")
    return [json.loads(line) for line in text.splitlines()]


# ----------------------------------------------------------------------------------------
# Two campaigns on one output


def test_a_second_campaign_on_a_locked_output_is_refused_naming_the_file(tmp_path):
    out = tmp_path / "runs.jsonl"
    hold = pathlib.Path(str(out) + ".hold")
    hold.touch()
    first = child(out, 4, 0.5, mode="hold")
    try:
        # the first campaign holds the file from before its first record to its end; it
        # waits in its progress callback until the hold file is removed
        assert first.stdout.readline().strip() == "first"
        second = child(out, 4, 0.5)
        code, text = finish(second)
        assert code == 0 and text.split() == ["busy", str(out)], text
        with pytest.raises(CampaignBusy, match=rf"out: {out} is being written by another"):
            execute(the_same_campaign(4, 0.5), out=out, progress=False)
        # a reader is not refused: it sees the finished records
        assert len(load_runs(out)) >= 1
    finally:
        hold.unlink()
    code, text = finish(first)
    assert code == 0 and text.split()[-1] == "finished", text
    lines = lines_of(out)
    assert sum("fingerprint" in line for line in lines) == 1 and len(lines) == 1 + 4
    again = execute(the_same_campaign(4, 0.5), out=out, progress=False)
    pd.testing.assert_frame_equal(
        reproducible(again),
        reproducible(execute(the_same_campaign(4, 0.5), progress=False)),
        check_exact=True,
    )


@pytest.mark.parametrize("attempt", range(3))
def test_two_campaigns_started_together_write_one_header(tmp_path, attempt):
    out = tmp_path / "out"
    procs = [child(out, 6, 0.5) for _ in range(2)]
    outcomes = [finish(p) for p in procs]
    words = [text.split() for _, text in outcomes]
    assert all(code == 0 for code, _ in outcomes), outcomes
    # each either ran the campaign (all of it, or what the other had not done) or was
    # refused while the other held the file
    assert all(w[-1] == "finished" or w == ["busy", str(out / "runs.jsonl")] for w in words)
    assert any(w[-1] == "finished" for w in words)
    lines = lines_of(out / "runs.jsonl")
    assert sum("fingerprint" in line for line in lines) == 1
    assert lines[0]["fingerprint"] == the_same_campaign(6, 0.5).fingerprint
    assert sorted(r["index"] for r in lines[1:]) == list(range(6))


# ----------------------------------------------------------------------------------------
# Damaged files


@pytest.fixture(scope="module")
def runs_file(tmp_path_factory) -> bytes:
    path = tmp_path_factory.mktemp("runs") / "runs.jsonl"
    execute(small(), out=path, progress=False)
    return path.read_bytes()


def _expected_problem(line: bytes) -> bool:
    """Whether a complete line is not one of a run's records (an independent reading)."""
    try:
        obj = json.loads(line.decode("utf-8"))
    except (UnicodeDecodeError, ValueError):
        return True
    if not isinstance(obj, dict) or not all(
        k in obj for k in ("index", "key", "seed", "status", "error")
    ):
        return True
    if "fingerprint" in obj and "format" in obj:
        return True
    index_ok = isinstance(obj["index"], int) and not isinstance(obj["index"], bool)
    strings_ok = isinstance(obj["key"], str) and isinstance(obj["status"], str)
    tables_ok = all(isinstance(obj.get(k, {}), dict) for k in ("inputs", "metrics"))
    return not (index_ok and strings_ok and tables_ok)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    data=st.data(),
    garbage=st.binary(max_size=12).filter(lambda b: b"\n" not in b),
)
def test_a_damaged_line_is_named_with_its_number(runs_file, data, garbage):
    lines = runs_file.split(b"\n")[:-1]
    k = data.draw(st.integers(1, len(lines) - 2), label="record line")  # not the last
    cut = data.draw(st.integers(0, len(lines[k])), label="cut")
    damaged = lines[k][:cut] + garbage
    lines[k] = damaged
    with tempfile.TemporaryDirectory() as tmp:
        path = pathlib.Path(tmp) / "runs.jsonl"
        raw = b"\n".join(lines) + b"\n"
        path.write_bytes(raw)
        if not damaged.strip():
            assert len(load_runs(path)) == len(lines) - 2  # a blank line is skipped
            return
        if not _expected_problem(damaged):
            load_runs(path)
            return
        for read in (lambda: load_runs(path), lambda: execute(small(), out=path, progress=False)):
            with pytest.raises(InvalidFile) as info:
                read()
            assert info.value.line == k + 1 and info.value.path == str(path)
            assert f"{path}, line {k + 1}: " in str(info.value)
            assert isinstance(info.value, br.InvalidInput)
        assert path.read_bytes() == raw  # neither reading changed it


def test_two_headers_left_by_an_old_race_are_named(runs_file, tmp_path):
    lines = runs_file.split(b"\n")[:-1]
    path = tmp_path / "runs.jsonl"
    path.write_bytes(b"\n".join([lines[0], lines[0], *lines[1:]]) + b"\n")
    with pytest.raises(InvalidFile, match=r"line 2: a second header"):
        execute(small(), out=path, progress=False)


@settings(max_examples=40, deadline=None)
@given(cut=st.integers(min_value=1))
def test_a_last_line_cut_short_is_dropped_and_redone(runs_file, cut):
    lines = runs_file.split(b"\n")[:-1]
    last = lines[-1]
    cut = cut % len(last)  # a strict prefix of the last record, maybe empty
    with tempfile.TemporaryDirectory() as tmp:
        path = pathlib.Path(tmp) / "runs.jsonl"
        raw = b"\n".join(lines[:-1]) + b"\n" + last[:cut]
        path.write_bytes(raw)
        assert len(load_runs(path)) == len(lines) - 2
        assert path.read_bytes() == raw  # a reader leaves it to the writer
        frame = execute(small(), out=path, progress=False)
        assert path.read_bytes().count(b"\n") == len(lines)
        assert lines_of(path)[1:-1] == [json.loads(x) for x in lines[1:-1]]
        assert len(frame) == 6


def test_a_header_cut_short_is_rewritten_but_a_foreign_file_is_kept(tmp_path):
    path = tmp_path / "runs.jsonl"
    path.write_bytes(b'{"format": "bearingrs-sw')
    assert len(execute(small(runs=1), out=path, progress=False)) == 2
    foreign = tmp_path / "notes.jsonl"
    foreign.write_bytes(b"my own notes, no newline")
    with pytest.raises(InvalidFile, match="not a bearingrs sweep file"):
        execute(small(runs=1), out=foreign, progress=False)
    assert foreign.read_bytes() == b"my own notes, no newline"


def test_an_unwritable_output_is_a_bearing_error_naming_it(tmp_path):
    if os.geteuid() == 0:
        pytest.skip("root writes into read-only folders")
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        with pytest.raises(br.errors.OutputError, match=str(folder)):
            execute(small(runs=1), out=folder, progress=False)
    finally:
        folder.chmod(0o700)


def test_an_output_under_a_file_is_an_output_error_naming_it(tmp_path):
    (tmp_path / "a-file").write_text("")
    with pytest.raises(br.errors.OutputError, match=r"a-file/out cannot be made"):
        execute(small(runs=1), out=tmp_path / "a-file" / "out", progress=False)


def test_an_output_that_is_a_folder_named_like_a_file_is_an_output_error(tmp_path):
    path = tmp_path / "runs.jsonl"
    path.mkdir()
    with pytest.raises(br.errors.OutputError, match=r"runs.jsonl cannot be opened"):
        execute(small(runs=1), out=path, progress=False)


# ----------------------------------------------------------------------------------------
# Interrupted campaigns


def test_ctrl_c_keeps_every_finished_run_and_a_resume_gives_the_same_numbers(tmp_path):
    out = tmp_path / "runs.jsonl"
    # runs of a tenth of a second or more on two threads: Ctrl-C lands with runs in flight
    p = child(out, 30, 60.0)
    try:
        assert p.stdout.readline().strip() == "first"
        time.sleep(0.5)
        p.send_signal(signal.SIGINT)
    finally:
        code, text = finish(p, timeout=60)
    words = text.split(maxsplit=1)
    assert code == 0 and words[0] == "interrupted", text
    returned = set(json.loads(words[1]))
    lines = lines_of(out)
    on_disk = {r["key"] for r in lines[1:]}
    # every run whose task returned a record is on disk; none is on disk twice
    assert returned == on_disk and len(on_disk) == len(lines) - 1
    assert 1 <= len(on_disk) < 30
    c = the_same_campaign(30, 60.0)
    resumed = execute(c, out=out, progress=False)
    assert len(lines_of(out)) == 1 + 30
    direct = execute(c, progress=False)
    pd.testing.assert_frame_equal(reproducible(resumed), reproducible(direct), check_exact=True)


@pytest.mark.parametrize("delay", [0.0, 0.4, 0.9])
def test_sigkill_at_any_moment_loses_at_most_the_runs_in_flight(tmp_path, delay):
    out = tmp_path / "runs.jsonl"
    p = child(out, 12, 30.0)
    time.sleep(delay)
    p.kill()
    p.communicate()
    if out.exists():
        raw = out.read_bytes()
        complete = raw[: raw.rfind(b"\n") + 1]
        for line in complete.splitlines():
            json.loads(line)  # every complete line is whole
    c = the_same_campaign(12, 30.0)
    resumed = execute(c, out=out, progress=False)
    lines = lines_of(out)
    assert sum("fingerprint" in line for line in lines) == 1 and len(lines) == 1 + 12
    direct = execute(c, progress=False)
    pd.testing.assert_frame_equal(reproducible(resumed), reproducible(direct), check_exact=True)


def test_an_exception_in_the_progress_callback_propagates_and_keeps_the_finished_runs(
    tmp_path,
):
    c = small()
    out = tmp_path / "runs.jsonl"

    class Stop(Exception):
        pass

    def progress(done, total):
        if done == 2:
            raise Stop("enough")

    with pytest.raises(Stop, match="enough"):
        execute(c, workers=2, out=out, progress=progress)
    lines = lines_of(out)
    assert len(lines) - 1 >= 2  # the two reported, and any other that had finished
    with pytest.raises(SystemExit):
        execute(c, workers=2, out=out, progress=lambda d, t: sys.exit(4))
    frame = execute(c, out=out, progress=False)
    pd.testing.assert_frame_equal(
        reproducible(frame), reproducible(execute(c, progress=False)), check_exact=True
    )


# ----------------------------------------------------------------------------------------
# Campaigns too long to list


class Stop(Exception):
    pass


def test_a_campaign_of_three_million_runs_starts_at_once(monkeypatch, tmp_path):
    made = []
    real = Campaign.run

    def counted(self, index):
        made.append(index)
        # an eager implementation fails here quickly instead of listing 3e6 runs
        assert len(made) <= 4 * BATCH, "runs are made ahead of need"
        return real(self, index)

    monkeypatch.setattr(Campaign, "run", counted)
    c = small(runs=1_000_000, grid={"controller.observer_gain": [1.0, 2.0, 3.0]})
    assert len(c) == 3_000_000
    totals = []

    def progress(done, total):
        totals.append(total)
        if done == 3:
            raise Stop

    with pytest.raises(Stop):
        execute(c, workers=1, out=tmp_path, progress=progress)
    assert totals == [3_000_000] * 3
    lines = lines_of(tmp_path / "runs.jsonl")
    assert lines[0]["runs"] == 3_000_000
    # the window of one worker: two batches ahead, every finished run written
    assert 3 <= len(lines) - 1 <= 2 * BATCH
    assert max(made) < 3 * BATCH
    made.clear()
    done_before = {r["index"] for r in lines[1:]}
    # resuming skips what is done without making those runs again, and goes on as lazily
    with pytest.raises(Stop):
        execute(c, workers=1, out=tmp_path, progress=progress)
    assert len(lines_of(tmp_path / "runs.jsonl")) - 1 >= 6 and max(made) < 6 * BATCH
    assert made and not set(made) & done_before


def test_grid_points_are_decoded_in_the_order_of_the_cartesian_product():
    grid = {
        "controller.observer_gain": [1.0, 2.0, 3.0],
        "controller.k_s": [1.0, 2.0],
        "simulation.dt": [1e-3, 2e-3, 5e-4, 1e-4],
    }
    c = small(grid=grid, runs=2, fixed={"simulation.t_final": 1.0})
    product = list(itertools.product(*grid.values()))
    assert len(c) == len(product) * 2
    for index in range(len(c)):
        point = product[index // 2]
        assert [c.run(index).inputs[k] for k in grid] == list(point)


def test_a_grid_far_too_large_to_list_is_indexed_directly():
    values = [float(v) for v in np.linspace(1.0, 3.0, 200)]
    grid = {
        "controller.observer_gain": values,
        "controller.k_s": values,
        "controller.k_theta": values,
        "simulation.dt": [1e-3, 2e-3],
    }
    c = small(grid=grid, runs=10**9, fixed={"simulation.t_final": 1.0})
    assert len(c) == 200**3 * 2 * 10**9
    last = c.run(len(c) - 1)
    assert [last.inputs[k] for k in grid] == [3.0, 3.0, 3.0, 2e-3]
    middle = c.run((((7 * 200 + 11) * 200 + 13) * 2 + 1) * 10**9 + 5)
    assert [middle.inputs[k] for k in grid] == [values[7], values[11], values[13], 2e-3]


# ----------------------------------------------------------------------------------------
# Integers at the 64-bit edges

EDGES = [
    -(2**63) - 1,
    -(2**63),
    -1,
    0,
    1,
    2**31,
    2**53 + 1,
    2**62,
    2**63 - 1,
    2**63,
    2**64 - 1,
    2**64,
    2**70,
]


def edge_values():
    plain = st.sampled_from(EDGES) | st.integers(-(2**80), 2**80)
    typed = st.sampled_from(
        [np.int64(2**63 - 1), np.uint64(2**64 - 1), np.int32(-1), np.uint8(255), np.int64(0)]
    )
    return plain | typed


@settings(max_examples=200, deadline=None)
@given(field=st.sampled_from(["runs", "seed"]), value=edge_values())
def test_campaign_counts_and_seeds_at_the_edges(field, value):
    v = int(value)
    # the small campaign has two grid points
    valid = 1 <= 2 * v <= 2**63 - 1 if field == "runs" else 0 <= v <= 2**63 - 1
    try:
        c = small(**{field: value})
    except br.InvalidInput as exc:
        assert exc.field == field and not valid
        return
    assert valid
    run = c.run(len(c) - 1)
    assert 0 <= run.seed < 2**63
    json.dumps(c.spec())  # the header can hold it


@settings(max_examples=60, deadline=None)
@given(field=st.sampled_from(["sample_every", "workers", "index"]), value=edge_values())
def test_run_sizes_at_the_edges_are_runs_or_named_refusals(field, value):
    c = small(runs=1, grid={"controller.observer_gain": [1.0]}, fixed={**SHORT})
    try:
        if field == "index":
            c.run(value)
        elif field == "workers":
            frame = execute(c, workers=value, progress=False)
            assert (frame["status"] == "ok").all()
        else:
            frame = br.sweep(
                br.scenarios.seed_example_corrected(),
                fixed={**SHORT, "simulation.sample_every": value},
                progress=False,
            )
            # a run that refuses its sample_every is a row naming it, not a raw error
            status = frame.loc[0, "status"]
            assert status == "ok" or "sample_every" in frame.loc[0, "error"]
    except br.InvalidInput as exc:
        assert field in str(exc)


# ----------------------------------------------------------------------------------------
# Sweep files spelled any way


def toml_value(v) -> str:
    """A TOML spelling of a plain value (the test's own writer, independent of the library)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return (
            "nan" if v != v else ("inf" if v > 0 else "-inf") if abs(v) == float("inf") else repr(v)
        )
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(x)}" for k, x in v.items()) + "}"


SCALAR = (
    st.integers(-(2**63), 2**63 - 1)
    | st.sampled_from([0, 1, -1, 2**63 - 1, -(2**63)])
    | st.floats(allow_nan=True)
    | st.booleans()
    | st.sampled_from(["base.toml", "min_distance", "uniform", "", "x"])
)
VALUE = st.recursive(
    SCALAR,
    lambda inner: (
        st.lists(inner, max_size=3)
        | st.dictionaries(
            st.sampled_from(["distribution", "low", "high", "mean", "std"]), inner, max_size=3
        )
    ),
    max_leaves=6,
)
SWEEP_KEYS = [
    "base",
    "seed",
    "runs",
    "metrics",
    "tolerance",
    "t_final",
    "dt",
    "sample_every",
    "safety_distance",
    "unknown",
]
FIELDS = [
    "controller.k_s",
    "controller.observer_gain",
    "initial.follower_positions",
    "simulation.dt",
    "models.0.theta",
    "nowhere.x",
]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    head=st.dictionaries(st.sampled_from(SWEEP_KEYS), VALUE, max_size=4),
    section=st.sampled_from(["grid", "random", "fixed"]),
    fields=st.dictionaries(st.sampled_from(FIELDS), VALUE, max_size=2),
)
def test_a_sweep_file_spelled_any_way_is_a_campaign_or_a_bearing_error(head, section, fields):
    with tempfile.TemporaryDirectory() as tmp:
        folder = pathlib.Path(tmp)
        br.scenarios.seed_example_corrected().save(folder / "base.toml")
        lines = ["[sweep]"]
        head = {"base": "base.toml", "t_final": 0.1, **head}
        lines += [f"{k} = {toml_value(v)}" for k, v in head.items()]
        lines += [f"[{section}]"] + [
            f"{json.dumps(k)} = {toml_value(v)}" for k, v in fields.items()
        ]
        path = folder / "sweep.toml"
        path.write_text("\n".join(lines) + "\n")
        try:
            c = Campaign.from_file(path)
        except br.BearingError:
            return
        assert len(c) >= 1
        json.dumps(c.spec())  # what the header records
