"""Campaign results on disk: one CSV row per finished trial, appended and synced as it finishes.

An interrupted campaign loses nothing. Every finished trial is on disk, and a row cut short by a
kill mid-write is dropped (and truncated away) on resume. Beside the CSV:

* ``<name>.campaign.json`` holds the spec, so that a resume cannot silently mix two campaigns
  (a resume without it is refused);
* ``<name>.lock`` is held (``filelock``) by the one campaign writing the file: a second one,
  resuming or starting, is refused instead of duplicating every trial;
* ``<name>.environment.jsonl`` gets one line per start and per resume: what the rows after it
  were made with (pegtube and its commit, Python, numpy, numba, MuJoCo, Dask, the CPU; the
  process that ran the campaign, not a Dask worker's). A stored row that replays differently
  elsewhere can be traced to a version or a CPU.

Every row is validated when read: its key (trial, strategy, fault), the booleans and the numbers.
A bad row or a second row of the same key is not used, and :attr:`ResultStore.problems` says which
lines were skipped and why, so that a report can say so.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from pegtube.campaign.spec import STORED_DEFAULTS, CampaignSpec
from pegtube.campaign.trial import COLUMNS
from pegtube.errors import PegtubeError

_BOOL = {"True": True, "False": False, "true": True, "false": False}
_BOOL_COLUMNS = {"ideal", "success", "reported_success", "truly_inserted", "false_success",
                 "entered_without_touching"}
_INT_COLUMNS = {"trial", "seed", "searches"}
_TEXT_COLUMNS = {"strategy", "fault", "method", "outcome", "fault_kind"}


def row_key(row: dict[str, Any]) -> tuple[int, str, str]:
    """(trial, strategy, fault) of a stored row (files from before fault classes: "none")."""
    return (int(row["trial"]), str(row["strategy"]), str(row.get("fault", "none")))


def spec_path(results: Path) -> Path:
    return results.with_name(results.name + ".campaign.json")


def lock_path(results: Path) -> Path:
    return results.with_name(results.name + ".lock")


def environment_path(results: Path) -> Path:
    return results.with_name(results.name + ".environment.jsonl")


def read_environments(results: str | Path) -> list[dict[str, Any]]:
    """The environments recorded beside a results file, oldest first ([] if none: an older file)."""
    p = environment_path(Path(results))
    try:
        lines = p.read_text().splitlines() if p.exists() else []
    except OSError:
        return []
    out = []
    for line in lines:
        try:
            rec = json.loads(line)
        except ValueError:
            continue  # a line cut short by a kill
        if isinstance(rec, dict):
            out.append(rec)
    return out


def _fmt(col: str, v: Any) -> str:
    if isinstance(v, float):
        if col == "outer_radius_mm" and v == math.inf:
            return "inf"  # a hole in a plate
        return "" if not math.isfinite(v) else repr(v)
    return str(v)


def _typed(col: str, v: str) -> Any:
    """The value of one stored field; ValueError if it cannot be what the column holds."""
    if col in _BOOL_COLUMNS:
        if v not in _BOOL:
            raise ValueError(f"{col}={v!r} is not True or False")
        return _BOOL[v]
    if col in _INT_COLUMNS:
        return int(v)
    if col in _TEXT_COLUMNS:
        return v
    if v == "":
        return math.nan
    return float(v)


def _command_line() -> str:
    """How this process was started, as a user would type it (``pegtube campaign ...``)."""
    import shlex
    import sys

    prog = Path(sys.argv[0]).name if sys.argv and sys.argv[0] else "python"
    return shlex.join(["pegtube" if prog in ("__main__.py", "pegtube") else prog, *sys.argv[1:]])


def _os_error(path: Path, exc: OSError, what: str) -> PegtubeError:
    return PegtubeError(f"cannot {what} {path}: {exc.strerror or exc}")


def read_spec(results: Path) -> CampaignSpec:
    """The spec stored beside a results file, or a one-line error (missing, unreadable, corrupt)."""
    sp = spec_path(results)
    if not sp.exists():
        raise PegtubeError(f"{sp} is missing: cannot tell which campaign made {results}")
    try:
        data = json.loads(sp.read_text())
        if isinstance(data, dict):  # a spec written before a key existed meant its old default
            data = {**STORED_DEFAULTS, **data}
        return CampaignSpec.from_mapping(data)
    except OSError as exc:
        raise _os_error(sp, exc, "read") from None
    except (ValueError, TypeError) as exc:  # JSONDecodeError and PegtubeError are ValueErrors
        raise PegtubeError(f"{sp} is corrupt ({str(exc).splitlines()[0]}); it cannot be used to "
                           f"resume or replay {results}") from None


class ResultStore:
    """Append-only CSV of trial rows, safe against interruption and against a second writer."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.problems: list[str] = []
        self.columns: list[str] = list(COLUMNS)  # of this file (fewer for one an older pegtube began)

    # --- writing ---------------------------------------------------------------------------------
    def check(self, spec: CampaignSpec, resume: bool) -> None:
        """Everything :meth:`start` would refuse, without writing anything."""
        if self.path.is_dir():
            raise PegtubeError(f"{self.path} is a directory; give a results file name (RESULTS.csv)")
        if not resume:
            if self.path.exists():
                raise PegtubeError(f"{self.path} already exists; use --resume to continue it or give a "
                                   "new results file (nothing was changed)")
            parent = self.path.parent
            if parent.exists() and not parent.is_dir():
                raise PegtubeError(f"cannot create {self.path}: {parent} is not a directory")
            return
        if not self.path.exists():
            raise PegtubeError(f"--resume: {self.path} does not exist yet; run without --resume first")
        if read_spec(self.path) != spec:
            raise PegtubeError(f"{self.path} was made by a different campaign spec "
                               f"({spec_path(self.path)}); resume with the same config or start a new "
                               "results file")
        try:
            with open(self.path, newline="") as fh:
                header = next(csv.reader(fh), [])
        except (OSError, UnicodeDecodeError, csv.Error) as exc:
            raise PegtubeError(f"{self.path} cannot be read as a results file ({exc})") from None
        if header != COLUMNS and not (header and set(header) <= set(COLUMNS)):
            raise PegtubeError(f"{self.path} line 1: its columns differ from this pegtube's; "
                               "start a new results file to continue with this version")
        self.columns = header  # a file from an older pegtube goes on with its own columns

    @contextmanager
    def locked(self) -> Iterator[None]:
        """Hold the results file's lock for the duration (one writer at a time)."""
        from filelock import FileLock, Timeout

        lock = FileLock(str(lock_path(self.path)), timeout=0)
        try:
            lock.acquire()
        except Timeout:
            raise PegtubeError(f"{self.path} is being written by another campaign (lock "
                               f"{lock_path(self.path)} is held); wait for it, or give another results "
                               "file") from None
        except OSError as exc:
            raise _os_error(lock_path(self.path), exc, "create the lock") from None
        try:
            yield
        finally:
            lock.release()

    def start(self, spec: CampaignSpec, resume: bool) -> set[tuple[int, str, str]]:
        """Open for a new campaign or a resume (call under :meth:`locked`); the keys already done."""
        self.check(spec, resume)
        if resume:
            self._drop_partial_tail()
            done = {row_key(r) for r in self.rows()}
            self._record_environment("resume")
            return done
        sp = spec_path(self.path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with open(self.path, "x", newline="") as fh:
                csv.writer(fh).writerow(COLUMNS)
                fh.flush()
                os.fsync(fh.fileno())
            sp.write_text(spec.to_json())
        except FileExistsError:
            raise PegtubeError(f"{self.path} already exists (created just now by someone else); "
                               "nothing was changed") from None
        except OSError as exc:
            for p in (self.path, sp):  # nothing half-made stays behind
                if p.exists() and p.stat().st_size <= len(",".join(COLUMNS)) + 2:
                    p.unlink()
            raise _os_error(self.path, exc, "create") from None
        self._record_environment("start")
        return set()

    def _record_environment(self, how: str) -> None:
        from pegtube._machine import environment

        line = json.dumps({"started": how, **environment(), "command": _command_line()}) + "\n"
        try:
            with open(environment_path(self.path), "a") as fh:
                fh.write(line)
        except OSError as exc:
            raise _os_error(environment_path(self.path), exc, "write") from None

    def append(self, row: dict[str, Any]) -> None:
        """Write one row and force it to disk (a one-line error if the disk refuses)."""
        buf = io.StringIO()
        csv.writer(buf).writerow([_fmt(c, row.get(c, "")) for c in self.columns])
        try:
            with open(self.path, "a", newline="") as fh:
                fh.write(buf.getvalue())
                fh.flush()
                os.fsync(fh.fileno())
        except OSError as exc:
            raise PegtubeError(f"cannot write to {self.path}: {exc.strerror or exc}; the trials already "
                               "saved are kept (run again with --resume when there is room)") from None

    # --- reading ---------------------------------------------------------------------------------
    def rows(self) -> list[dict[str, Any]]:
        """All complete, valid rows, typed, one per key; what was skipped is in :attr:`problems`."""
        if not self.path.exists():
            raise PegtubeError(f"{self.path} does not exist")
        if self.path.is_dir():
            raise PegtubeError(f"{self.path} is a directory, not a results file")
        try:
            with open(self.path, newline="") as fh:
                text = fh.read()
        except UnicodeDecodeError:
            raise PegtubeError(f"{self.path} is not a text CSV file (not UTF-8)") from None
        except OSError as exc:
            raise _os_error(self.path, exc, "read") from None
        if not text.strip():
            raise PegtubeError(f"{self.path} is empty; not a pegtube campaign results file")
        lines = text.splitlines(keepends=True)
        self.problems = []
        if lines and not lines[-1].endswith("\n"):
            lines = lines[:-1]  # a row cut short by an interruption
            self.problems.append(f"line {len(lines) + 1}: cut short (an interrupted write), skipped")
        try:
            reader = csv.reader(lines)
            header = next(reader)
        except (csv.Error, StopIteration):
            raise PegtubeError(f"{self.path} line 1: not a pegtube campaign results header") from None
        if "trial" not in header or "strategy" not in header:
            raise PegtubeError(f"{self.path} line 1: not a pegtube campaign results header")
        out: list[dict[str, Any]] = []
        seen: dict[tuple[int, str, str], int] = {}
        for lineno, fields_ in enumerate(reader, start=2):
            if len(fields_) != len(header):
                self.problems.append(f"line {lineno}: {len(fields_)} fields, expected {len(header)}; skipped")
                continue
            try:
                row = {k: _typed(k, v) for k, v in zip(header, fields_, strict=True)}
                key = row_key(row)
            except ValueError as exc:
                self.problems.append(f"line {lineno}: {exc}; skipped")
                continue
            if key in seen:
                self.problems.append(f"line {lineno}: a second row of trial {key[0]} {key[1]} "
                                     f"({key[2]}), first on line {seen[key]}; skipped")
                continue
            seen[key] = lineno
            out.append(row)
        return out

    def _drop_partial_tail(self) -> None:
        data = self.path.read_bytes()
        if data and not data.endswith(b"\n"):
            cut = data.rfind(b"\n") + 1
            with open(self.path, "r+b") as fh:
                fh.truncate(cut)
