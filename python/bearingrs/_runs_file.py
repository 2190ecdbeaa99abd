"""A campaign's runs file: a JSON header line, then one JSON line per finished run; read
with the place of any damage named, and locked for as long as a campaign writes it.

The lock is ``flock`` on the file itself (``msvcrt.locking`` on Windows), taken without
waiting when the file is opened and released when it is closed, or by the system when the
process dies: two campaigns can never both write a header, and a killed one leaves no stale
lock. Each line is written with one ``write`` of the whole line, so a process killed at any
moment leaves at most a last line without its newline; that line (a run in flight) is
dropped by the next writer, and ignored by readers.
"""

from __future__ import annotations

import json
import os
import pathlib
from typing import Any

from .errors import CampaignBusy, InvalidFile, OutputError

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

#: What every record has (``inputs`` and ``metrics`` are optional tables).
RECORD_KEYS = ("index", "key", "seed", "status", "error")


def _lock(fd: int) -> bool:
    """Takes the file's exclusive lock without waiting; ``False`` when another holds it."""
    if fcntl is not None:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return False
        return True
    import msvcrt  # pragma: no cover - Windows

    try:  # pragma: no cover - Windows
        msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)
    except OSError:  # pragma: no cover - Windows
        return False
    return True  # pragma: no cover - Windows


def _bad(path: Any, line: int, problem: str) -> InvalidFile:
    return InvalidFile(f"out: {path}, line {line}: {problem}", path=path, line=line)


def _record(obj: Any, path: Any, line: int) -> dict:
    if not isinstance(obj, dict):
        raise _bad(path, line, f"a JSON {type(obj).__name__}, not a run's record")
    if "format" in obj and "fingerprint" in obj:
        raise _bad(
            path,
            line,
            "a second header: two campaigns wrote to this file at once (before bearingrs "
            "locked runs files); keep the lines of one of them, or remove the file",
        )
    for k in RECORD_KEYS:
        if k not in obj:
            raise _bad(path, line, f"a record without {k!r}; expected the keys {RECORD_KEYS}")
    if isinstance(obj["index"], bool) or not isinstance(obj["index"], int):
        raise _bad(path, line, f"index = {obj['index']!r}; expected an integer")
    if not isinstance(obj["key"], str) or not isinstance(obj["status"], str):
        raise _bad(path, line, "key and status must be strings")
    for k in ("inputs", "metrics"):
        if not isinstance(obj.get(k, {}), dict):
            raise _bad(path, line, f"{k} = {obj[k]!r}; expected a table")
    return obj


def parse(raw: bytes, path: Any, fmt: str) -> tuple[dict | None, list[dict], int]:
    """``(header, records, end)`` of a runs file's bytes, ``end`` being the length of its
    complete lines (what is after it is a line cut short). A damaged complete line raises
    :class:`InvalidFile` naming the file and the line (from 1)."""
    end = raw.rfind(b"\n") + 1
    tail = raw[end:]
    lines = raw[:end].split(b"\n")[:-1]
    header: dict | None = None
    records: list[dict] = []
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            obj = json.loads(line.decode("utf-8"))
        except UnicodeDecodeError as exc:
            if header is None:
                raise _not_ours(path) from None
            raise _bad(path, number, f"not UTF-8 text (byte {exc.start})") from None
        except json.JSONDecodeError as exc:
            if header is None:
                raise _not_ours(path) from None
            raise _bad(path, number, f"not JSON ({exc.msg} at column {exc.colno})") from None
        if header is None:
            if not isinstance(obj, dict) or obj.get("format") != fmt or "fingerprint" not in obj:
                raise _not_ours(path)
            header = obj
            continue
        records.append(_record(obj, path, number))
    if header is None and tail and not _could_be_header(tail, fmt):
        raise _not_ours(path)
    return header, records, end


def _could_be_header(tail: bytes, fmt: str) -> bool:
    """Whether ``tail`` is the start of a header cut short (so that dropping it loses nothing
    that was not ours)."""
    start = json.dumps({"format": fmt})[:-1].encode()
    n = min(len(tail), len(start))
    return tail[:n] == start[:n]


def _not_ours(path: Any) -> InvalidFile:
    return InvalidFile(
        f"out: {path} is not a bearingrs sweep file; give another path", path=path, line=1
    )


def read(path: pathlib.Path, fmt: str) -> tuple[dict | None, list[dict]]:
    """The header and the complete records of a runs file, leaving the file as it is (it may
    be being written)."""
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise InvalidFile(f"path: {path} cannot be read ({exc.strerror})", path=path) from None
    header, records, _ = parse(raw, path, fmt)
    return header, records


class RunsFile:
    """A runs file opened for appending, with its lock held until :meth:`close`."""

    def __init__(self, path: pathlib.Path, fmt: str):
        self.path = path
        flags = os.O_RDWR | os.O_CREAT | os.O_APPEND | getattr(os, "O_CLOEXEC", 0)
        try:
            self.fd: int | None = os.open(path, flags, 0o666)
        except OSError as exc:
            raise OutputError(
                f"out: {path} cannot be opened for writing ({exc.strerror})", path=path
            ) from None
        if not _lock(self.fd):
            os.close(self.fd)
            self.fd = None
            raise CampaignBusy(
                f"out: {path} is being written by another campaign (its lock is held); wait "
                "for it to finish, or give another out",
                path=path,
            )
        try:
            raw = self._read_all()
            self.header, self.records, end = parse(raw, path, fmt)
            if end < len(raw):
                # the line of a run in flight when a process was killed
                os.ftruncate(self.fd, end)
        except BaseException:
            self.close()
            raise

    def _read_all(self) -> bytes:
        assert self.fd is not None
        os.lseek(self.fd, 0, os.SEEK_SET)  # appends go to the end whatever the position
        chunks = []
        while chunk := os.read(self.fd, 1 << 24):
            chunks.append(chunk)
        return b"".join(chunks)

    def append(self, obj: Any) -> None:
        """Writes ``obj`` as one JSON line, with as few ``write`` calls as the system allows
        (one, for a line of ordinary length). Interrupted in the middle (Ctrl-C between two
        partial writes), the file is cut back to where the line began, so that a later line
        never follows half of one."""
        assert self.fd is not None
        data = memoryview((json.dumps(obj) + "\n").encode())
        start = os.fstat(self.fd).st_size
        try:
            while data:
                data = data[os.write(self.fd, data) :]
        except OSError as exc:
            self._cut(start)
            raise OutputError(
                f"out: {self.path} cannot be written ({exc.strerror}); the runs recorded "
                "so far are kept, and a rerun goes on from them",
                path=self.path,
            ) from None
        except BaseException:
            self._cut(start)
            raise

    def _cut(self, size: int) -> None:
        try:
            os.ftruncate(self.fd, size)  # type: ignore[arg-type]
        except OSError:
            pass  # a half line left here is dropped by the next reader as cut short

    def close(self) -> None:
        """Flushes the file to the disk and releases the lock."""
        if self.fd is None:
            return
        fd, self.fd = self.fd, None
        try:
            os.fsync(fd)
        except OSError:
            pass  # not every file system syncs; the lines are written either way
        finally:
            os.close(fd)
