"""Errors keep their cause: an exception raised by a progress callback or a signal handler
comes back as itself, and no raw built-in escapes from campaign and result files or from
sizes beyond 64 bits (each is a BearingError naming the file or the field)."""

from __future__ import annotations

import io
import json
import pathlib
import re
import signal
import struct
import tempfile
import zipfile

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import bearingrs as br
from bearingrs import _result_file, scenario_file
from bearingrs.errors import InvalidFile
from bearingrs.result import load as load_result


class Custom(Exception):
    pass


class CustomBase(BaseException):
    pass


RAISED = [
    ValueError("from the callback"),
    ZeroDivisionError("division"),
    Custom("custom"),
    CustomBase("a BaseException of the user's"),
    br.InvalidInput("field: the user's own"),
    SystemExit(3),
    KeyboardInterrupt(),
]

SCENARIOS = {
    # one thread: the callback is called from inside the time loop
    "seed_example": lambda: br.scenarios.seed_example(),
    # 1 054 followers: the time loop runs on the pool and this thread watches it
    "lattice": lambda: br.scenarios.planar_lattice(33, 32),
}


@pytest.mark.parametrize("name", list(SCENARIOS))
@pytest.mark.parametrize("exc", RAISED, ids=lambda e: type(e).__name__)
@pytest.mark.parametrize("after", [1, 3])
def test_a_callback_exception_propagates_as_itself(name, exc, after):
    sc = SCENARIOS[name]()
    calls = []

    def progress(step, total):
        calls.append((step, total))
        if len(calls) == after:
            raise exc

    # far longer than the test may take: it ends only through the callback
    with pytest.raises(BaseException) as info:
        sc.simulate(1e5, 1e-4, 10**7, progress=progress)
    assert info.value is exc
    assert type(info.value) is type(exc)  # not SimulationInterrupted, not wrapped
    assert len(calls) == after
    step, total = calls[-1]
    assert 0 < step < total
    note = f"at step {step} of {total}"
    assert any(note in n for n in getattr(info.value, "__notes__", []))


def test_sys_exit_in_a_callback_is_not_swallowed():
    sc = br.scenarios.seed_example()

    def progress(step, total):
        raise SystemExit(7)

    with pytest.raises(SystemExit) as info:
        sc.simulate(1e5, 1e-4, 10**7, progress=progress)
    assert info.value.code == 7


def test_a_signal_handler_exception_propagates_as_itself():
    sc = br.scenarios.seed_example()

    def on_alarm(signum, frame):
        raise TimeoutError("the user's deadline")

    previous = signal.signal(signal.SIGALRM, on_alarm)
    try:
        signal.setitimer(signal.ITIMER_REAL, 0.3)
        with pytest.raises(TimeoutError, match="the user's deadline"):
            sc.simulate(1e5, 1e-4, 10**7, progress=False)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def test_a_callback_that_returns_normally_changes_nothing():
    sc = br.scenarios.seed_example()
    seen = []
    res = sc.simulate(2.0, 1e-4, 100, progress=lambda s, t: seen.append((s, t)))
    plain = sc.simulate(2.0, 1e-4, 100, progress=False)
    assert (res.q == plain.q).all()
    assert seen and seen[-1][0] == seen[-1][1] == 20000


# ----------------------------------------------------------------------------------------
# Result files that are damaged, crafted or not results at all


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """A small result file, its members as saved, and the result itself."""
    sc = br.scenarios.seed_example()
    res = sc.simulate(0.5, 1e-3, 50, progress=False)
    path = tmp_path_factory.mktemp("result") / "run.npz"
    res.save(path)
    with np.load(path, allow_pickle=False) as data:
        members = {k: data[k] for k in data.files}
    return path, members, res


def write_npz(path, members, allow_pickle=False):
    with path.open("wb") as fh:
        if allow_pickle:
            np.savez(fh, **members)
        else:
            np.savez_compressed(fh, **members)


def expect_invalid(path, member=None, match=None, **kw):
    with pytest.raises(InvalidFile) as info:
        br.Result.load(path) if not kw else load_result(path, **kw)
    assert info.value.path == str(path) and str(path) in str(info.value)
    if member is not None:
        assert info.value.member == member, str(info.value)
        assert repr(member) in str(info.value)
    if match is not None:
        assert re.search(match, str(info.value)), str(info.value)
    return info.value


def test_a_saved_result_loads_back_equal(saved):
    path, _, res = saved
    back = br.Result.load(path)
    assert back == res and back.scenario == res.scenario


MEMBERS = [*_result_file.FLOAT_MEMBERS, "n_params", "metadata"]


@pytest.mark.parametrize("member", MEMBERS)
def test_a_missing_member_is_named(saved, tmp_path, member):
    _, members, _ = saved
    crafted = {k: v for k, v in members.items() if k != member}
    path = tmp_path / "crafted.npz"
    write_npz(path, crafted)
    expect_invalid(path, member=member, match="missing")


SCALARS = (
    hnp.boolean_dtypes()
    | hnp.integer_dtypes()
    | hnp.unsigned_integer_dtypes()
    | hnp.floating_dtypes()
    | hnp.complex_number_dtypes()
    | hnp.datetime64_dtypes()
    | hnp.timedelta64_dtypes()
    | hnp.unicode_string_dtypes(max_len=4)
    | hnp.byte_string_dtypes(max_len=4)
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data(), member=st.sampled_from(MEMBERS))
def test_a_member_of_another_dtype_or_shape_is_named(saved, data, member):
    members = saved[1]
    original = members[member]
    same_shape = data.draw(st.booleans(), label="same shape")
    shape = (
        original.shape
        if same_shape
        else data.draw(hnp.array_shapes(min_dims=0, max_dims=4, min_side=0, max_side=4))
    )
    dtype = data.draw(SCALARS | st.just(original.dtype), label="dtype")
    value = data.draw(hnp.arrays(dtype, shape), label="value")
    crafted = {**members, member: value}
    # an independent reading of what save writes: same dtype family and width, same shape,
    # and for the counts and the metadata the same values
    if member == "metadata":
        valid = value.shape == () and value.dtype.kind == "U" and str(value) == str(original)
    elif member == "n_params":
        valid = (
            value.dtype.kind in "iu"
            and value.shape == original.shape
            and np.array_equal(value, original)
        )
    else:
        valid = value.dtype.kind == "f" and value.dtype.itemsize == 8 and shape == original.shape
    with tempfile.TemporaryDirectory() as tmp:
        path = pathlib.Path(tmp) / "crafted.npz"
        write_npz(path, crafted)
        if valid:
            back = br.Result.load(path)
            got = back.theta_hat.stacked if member == "theta_hat_stacked" else None
            if member in _result_file.FLOAT_MEMBERS:
                got = got if got is not None else getattr(back, member)
                assert np.array_equal(got, value, equal_nan=True)
            return
        expect_invalid(path, member=member if member != "metadata" or shape != () else None)


class Trap:
    """An object whose unpickling would leave a mark."""

    def __reduce__(self):
        return (_spring, ())


SPRUNG = []


def _spring():
    SPRUNG.append(1)
    return 0


@pytest.mark.parametrize("member", ["q", "metadata", "n_params"])
def test_an_object_array_is_refused_and_never_unpickled(saved, tmp_path, member):
    _, members, _ = saved
    trap = np.empty(3, dtype=object)
    trap[:] = [Trap(), Trap(), Trap()]
    path = tmp_path / "trap.npz"
    write_npz(path, {**members, member: trap}, allow_pickle=True)
    expect_invalid(path, member=member, match="Python objects")
    assert SPRUNG == []


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_a_truncated_or_flipped_file_is_an_invalid_file_or_the_same_result(saved, data):
    path, _, res = saved
    raw = path.read_bytes()
    kind = data.draw(st.sampled_from(["truncate", "flip", "zero run"]))
    k = data.draw(st.integers(0, len(raw) - 1), label="position")
    if kind == "truncate":
        damaged = raw[:k]
    elif kind == "flip":
        bit = data.draw(st.integers(0, 7), label="bit")
        damaged = raw[:k] + bytes([raw[k] ^ (1 << bit)]) + raw[k + 1 :]
    else:
        n = data.draw(st.integers(1, 64), label="length")
        damaged = raw[:k] + bytes(min(n, len(raw) - k)) + raw[k + n :]
    with tempfile.TemporaryDirectory() as tmp:
        p = pathlib.Path(tmp) / "damaged.npz"
        p.write_bytes(damaged)
        try:
            back = br.Result.load(p)
        except InvalidFile as exc:
            assert str(p) in str(exc)
            return
        except br.BearingError as exc:  # the scenario's own reader, naming the file
            assert str(p) in str(exc)
            return
        # a change the archive does not use (a comment, a time stamp): the same result
        assert back == res


def _lie_about_size(raw: bytes, name: bytes, size: int) -> bytes:
    """The archive with the declared uncompressed size of member ``name`` set to ``size``,
    in its central directory and its local header (archives written without zip64)."""
    out = bytearray(raw)
    at = 0
    while (at := out.find(b"PK\x01\x02", at)) >= 0:
        n = struct.unpack_from("<H", out, at + 28)[0]
        if bytes(out[at + 46 : at + 46 + n]) == name:
            struct.pack_into("<I", out, at + 24, size)
            local = struct.unpack_from("<I", out, at + 42)[0]
            struct.pack_into("<I", out, local + 22, size)
        at += 4
    return bytes(out)


def test_a_member_that_expands_past_its_declared_size_is_refused(saved, tmp_path):
    members = saved[1]
    buf = io.BytesIO()
    np.save(buf, members["V2"])
    honest = buf.getvalue()
    # 256 MiB of zeros after the member's array: a few hundred kilobytes compressed
    bomb = tmp_path / "bomb.npz"
    with zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as zf:
        for k, v in members.items():
            b = io.BytesIO()
            np.save(b, v)
            zf.writestr(f"{k}.npy", b.getvalue())
        with zf.open("V3.npy", "w") as fh:
            fh.write(honest)
            zero = bytes(1 << 20)
            for _ in range(256):
                fh.write(zero)
    raw = bomb.read_bytes()
    assert len(raw) < 2 * 2**20
    bomb.write_bytes(_lie_about_size(raw, b"V3.npy", len(honest)))
    # read no further than declared: refused whatever the stream holds
    expect_invalid(bomb, member="V3", match=r"declared|damaged")


def test_members_that_expand_beyond_the_budget_are_refused_before_reading(saved, tmp_path):
    path = saved[0]
    declared = sum(i.file_size for i in zipfile.ZipFile(path).infolist())
    expect_invalid(path, match=r"expand to \d+ bytes, more than max_bytes", max_bytes=declared - 1)
    assert load_result(path, max_bytes=declared) == br.Result.load(path)
    for bad in (-1, 1.5, "8", True):
        with pytest.raises(InvalidFile, match="max_bytes"):
            load_result(path, max_bytes=bad)


def test_files_that_are_not_results_are_named_for_what_they_are(saved, tmp_path):
    _, members, _ = saved
    scenario = tmp_path / "scenario.toml"
    br.scenarios.seed_example().save(scenario)
    expect_invalid(
        scenario,
        match=r"this is a scenario file, not a result; load it with "
        r"bearingrs.Scenario.load",
    )
    npy = tmp_path / "array.npy"
    np.save(npy, members["q"])
    expect_invalid(npy, match="a single .npy array")
    for name, content in (("empty.npz", b""), ("text.npz", b"hello"), ("zip.npz", b"PK\x03\x04")):
        p = tmp_path / name
        p.write_bytes(content)
        expect_invalid(p)
    expect_invalid(tmp_path, match="a folder")
    expect_invalid(tmp_path / "missing.npz", match="does not exist")
    extra = tmp_path / "extra.npz"
    write_npz(extra, {**members, "payload": np.zeros(3)})
    expect_invalid(extra, member="payload", match="not a member")


def test_a_scenario_that_does_not_match_the_arrays_is_named(saved, tmp_path):
    _, members, _ = saved
    meta = json.loads(str(members["metadata"]))
    other = br.scenarios.planar_lattice(3, 3)
    meta["scenario_toml"] = scenario_file.dumps(scenario_file.to_document(other))
    path = tmp_path / "mismatch.npz"
    write_npz(path, {**members, "metadata": np.array(json.dumps(meta))})
    expect_invalid(path, member="metadata", match="its scenario has")
    meta["scenario_toml"] = "[formation\n"
    write_npz(path, {**members, "metadata": np.array(json.dumps(meta))})
    expect_invalid(path, member="metadata", match="not valid TOML")
    write_npz(path, {**members, "metadata": np.array("[1, 2]")})
    expect_invalid(path, member="metadata", match="a JSON list")


def test_save_into_a_missing_folder_is_an_output_error(saved, tmp_path):
    _, _, res = saved
    with pytest.raises(br.errors.OutputError, match="nowhere"):
        res.save(tmp_path / "nowhere" / "run.npz")
    assert not list(tmp_path.glob("**/*.part"))


# ----------------------------------------------------------------------------------------
# Sizes at the 64-bit edges, through the public simulate

EDGES = (-(2**64), -(2**63), -1, 0, 1, 2, 2**31, 2**32, 2**53 + 1, 2**62, 2**63 - 1, 2**63)
TYPED = (np.int64(2**63 - 1), np.uint64(2**64 - 1), np.int8(-1), np.uint32(7))
EDGE_INTS = st.sampled_from([*EDGES, 2**64 - 1, 2**64, 2**70, 2**200, *TYPED])


@settings(max_examples=80, deadline=None)
@given(field=st.sampled_from(["sample_every", "max_output_bytes"]), value=EDGE_INTS)
def test_simulate_sizes_at_the_edges_run_or_name_the_field(field, value):
    sc = br.scenarios.seed_example()
    kwargs = {"sample_every": 1, field: value}
    try:
        res = sc.simulate(0.01, 1e-3, progress=False, **kwargs)
    except br.InvalidInput as exc:
        if field == "max_output_bytes" and int(value) >= 1:
            # eleven samples over the budget: the core names what to raise
            assert "budget" in str(exc) and int(value) < 11 * 856 * 2, str(exc)
        else:
            assert exc.field == field and int(value) < 1, str(exc)
        return
    assert int(value) >= 1
    expected = 11
    if field == "sample_every":
        # steps 0, k, 2k, ... and the last (step 10)
        expected = len(set(range(0, 11, min(int(value), 10))) | {10})
    assert len(res.t) == expected


def test_a_progress_bar_whose_terminal_is_gone_does_not_stop_the_run():
    from bearingrs import _progress

    class Gone:
        def isatty(self):
            return True

        def write(self, text):
            raise BrokenPipeError(32, "Broken pipe")

        def flush(self):
            raise ValueError("I/O operation on closed file")

    bar = _progress.ProgressBar("simulating", stream=Gone(), delay=0.0)
    with pytest.raises(BrokenPipeError):
        Gone().write("")  # what the bar meets
    bar(1, 10)
    assert not bar.enabled
    bar = _progress.ProgressBar("simulating", stream=Gone(), delay=0.0)
    sc = br.scenarios.seed_example()
    # 2e6 steps (about a second): the bar is asked several times before the end
    res = sc.simulate(200.0, 1e-4, 10_000, progress=bar)
    assert not bar.enabled and len(res.t) == 201


@pytest.mark.parametrize("n_followers", [None, 4, 3, 5, -1, True, 2**70, "4", 4.0])
def test_a_file_of_the_older_layout_loads_or_names_its_follower_count(saved, tmp_path, n_followers):
    _, members, res = saved
    legacy = {k: v for k, v in members.items() if k not in ("theta_hat_stacked", "n_params")}
    for i, th in enumerate(res.theta_hat):
        legacy[f"theta_hat_{i}"] = np.asarray(th)
    meta = json.loads(str(members["metadata"]))
    if n_followers is None:
        del meta["n_followers"]
    else:
        meta["n_followers"] = n_followers
    legacy["metadata"] = np.array(json.dumps(meta))
    path = tmp_path / "legacy.npz"
    write_npz(path, legacy)
    if n_followers == 4 and not isinstance(n_followers, (bool, float)):
        assert br.Result.load(path) == res
    elif n_followers in (3, 5):
        # one estimate left over, or one missing: named
        expect_invalid(path, member="theta_hat_3" if n_followers == 3 else "theta_hat_4")
    else:
        expect_invalid(path, member="metadata", match="n_followers")


def test_a_damaged_time_axis_is_named_as_such(saved, tmp_path):
    # t with no samples, every other member with 11: t is the one named
    members = {**saved[1], "t": np.zeros(0)}
    path = tmp_path / "empty_t.npz"
    write_npz(path, members)
    expect_invalid(path, member="t")
