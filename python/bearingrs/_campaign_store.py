"""Where a campaign's runs go: the runs file (one JSON line per finished run, locked for
the whole campaign; see :mod:`bearingrs._runs_file`) and the DataFrame read back from it."""

from __future__ import annotations

import os
import pathlib
from typing import Iterable

from . import _runs_file as _runs_file_io
from ._campaign_plan import _FORMAT, Campaign
from ._optional import optional
from .errors import InvalidFile, InvalidInput, OutputError


def _require_pandas():
    return optional(
        "pandas",
        "bearingrs.sweep() returns a pandas DataFrame: pip install 'bearingrs[sweep]' "
        "(or 'bearingrs[dask]' to run on a Dask cluster too)",
    )


def _runs_file(out: str | os.PathLike) -> pathlib.Path:
    p = pathlib.Path(out)
    folder = p.parent if p.suffix == ".jsonl" else p
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(
            f"out: the folder {folder} cannot be made ({exc.strerror})", path=folder
        ) from None
    return p if p.suffix == ".jsonl" else p / "runs.jsonl"


def load_runs(path: str | os.PathLike):
    """The runs recorded in a runs file (or a directory holding ``runs.jsonl``) as a
    DataFrame, one row per run, ordered by index. The file is not changed (a campaign may
    be writing it): a last line cut short is left out, and a damaged line raises
    :class:`~bearingrs.errors.InvalidFile` naming the file and the line."""
    p = pathlib.Path(path)
    if p.is_dir():
        p = p / "runs.jsonl"
    if not p.exists():
        raise InvalidInput(f"path: {p} does not exist")
    _, records = _runs_file_io.read(p, _FORMAT)
    return _frame(records)


def _frame(records: Iterable[dict]):
    pd = _require_pandas()
    rows = []
    # a run written twice (an interruption between its write and its bookkeeping) is one row
    unique = {r["key"]: r for r in records}
    for r in sorted(unique.values(), key=lambda r: r["index"]):
        row = {"index": r["index"], "key": r["key"], "seed": r["seed"]}
        row.update(r.get("inputs", {}))
        row["status"] = r["status"]
        row["error"] = r["error"]
        row.update(r.get("metrics", {}))
        rows.append(row)
    frame = pd.DataFrame(rows)
    if len(frame):
        frame = frame.set_index("index", drop=False)
        frame.index.name = None
    return frame


class _Writer:
    """Where finished runs go: a runs file, opened and locked for the whole campaign (see
    :mod:`bearingrs._runs_file`), or nowhere."""

    def __init__(self, path: pathlib.Path | None, campaign: Campaign):
        self.file: _runs_file_io.RunsFile | None = None
        self.done: dict[str, dict] = {}
        if path is None:
            return
        self.file = _runs_file_io.RunsFile(path, _FORMAT)
        try:
            header = self.file.header
            if header is not None and header.get("fingerprint") != campaign.fingerprint:
                raise InvalidFile(
                    f"out: {path} holds the runs of another campaign (fingerprint "
                    f"{header.get('fingerprint')}, this one is {campaign.fingerprint}); "
                    "give another output or remove that file",
                    path=path,
                    line=1,
                )
            self.done = {r["key"]: r for r in self.file.records}
            if header is None:
                from ._core import __version__

                self.file.append(
                    {
                        "format": _FORMAT,
                        "fingerprint": campaign.fingerprint,
                        "bearingrs": __version__,
                        "runs": len(campaign),
                        "spec": campaign.spec(),
                    }
                )
        except BaseException:
            self.file.close()
            raise

    def write(self, record: dict) -> None:
        if self.file is not None:
            self.file.append(record)

    def close(self) -> None:
        if self.file is not None:
            self.file.close()
