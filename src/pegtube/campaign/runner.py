"""Run a campaign on Dask: the local cores by default, or any distributed cluster."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, NamedTuple

from pegtube.campaign.spec import CampaignSpec, TrialSpec, make_trials
from pegtube.campaign.store import ResultStore, read_spec, row_key
from pegtube.campaign.trial import run_trial
from pegtube.errors import PegtubeError, check_number

_MAX_WORKERS_PER_CORE = 4


def _probe(scheduler: str) -> None:
    """A TCP scheduler that refuses the connection is named at once (Dask retries until its
    10 s timeout); anything else is Dask's to judge."""
    import socket
    from urllib.parse import urlsplit

    url = urlsplit(scheduler)
    if url.scheme != "tcp" or url.hostname is None or url.port is None:
        return
    try:
        socket.create_connection((url.hostname, url.port), timeout=10.0).close()
    except ConnectionRefusedError:
        raise PegtubeError(f"cannot reach the Dask scheduler at {scheduler}: the connection was refused "
                           "(is the scheduler running, and is the port right?)") from None
    except OSError:
        pass  # unreachable, a timeout, a name that does not resolve: Client says it


def _client(scheduler: str | None, workers: int | None, dashboard: str | None = None) -> Any:
    from dask.distributed import Client, LocalCluster

    if scheduler:
        _probe(scheduler)
        try:
            return Client(scheduler, timeout="10s")
        except OSError as exc:
            raise PegtubeError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
    n = workers or os.cpu_count() or 1
    # no dashboard unless asked; the scheduler's HTTP endpoints on a free loopback port
    quiet = {"dashboard_address": None, "scheduler_kwargs": {"dashboard_address": "127.0.0.1:0"}}
    kw: dict[str, Any] = {"dashboard_address": dashboard} if dashboard else quiet
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                           silence_logs=40, **kw)
    if dashboard:
        sys.stderr.write(f"dask dashboard: {cluster.dashboard_link}\n")
    return Client(cluster)


def run_campaign(spec: CampaignSpec, results: str | Path, *, scheduler: str | None = None,
                 workers: int | None = None, resume: bool = False, progress: bool = True,
                 on_row: Callable[[dict[str, Any]], None] | None = None,
                 dashboard: str | None = None) -> int:
    """Run every trial not yet in ``results``; rows are appended as trials finish.

    Args:
        spec: the campaign.
        results: CSV path (a ``.campaign.json`` with the spec is written beside it).
        scheduler: ``tcp://HOST:PORT`` of a Dask scheduler; None starts a LocalCluster.
        workers: local worker processes (default: all cores); 0: none, the trials run one after
            another in this process, without Dask (for a debugger or a profiler, or a campaign
            of a few trials). Not with ``scheduler`` or ``dashboard``.
        resume: continue an existing results file made by the same spec.
        progress: a tqdm bar with ETA on stderr.
        on_row: called with each finished row.
        dashboard: serve Dask's dashboard at this address (``127.0.0.1:8787``); default none.

    Returns:
        The number of trials run now.
    """
    if workers is not None:
        check_number("workers", workers, lo=0, hi=_MAX_WORKERS_PER_CORE * (os.cpu_count() or 1), integer=True)
    if workers == 0 and (scheduler or dashboard):
        raise PegtubeError(f"workers=0 runs the trials in this process: not with a "
                           f"{'scheduler' if scheduler else 'dashboard'}; give workers=1 or more")
    store = ResultStore(results)
    store.check(spec, resume)  # refuse before anything starts or is written
    with store.locked():
        return _run(store, spec, resume, scheduler, workers, progress, on_row, dashboard)


def _run(store: ResultStore, spec: CampaignSpec, resume: bool, scheduler: str | None, workers: int | None,
         progress: bool, on_row: Callable[[dict[str, Any]], None] | None, dashboard: str | None) -> int:
    trials = make_trials(spec)
    if resume and {t.key for t in trials} <= {row_key(r) for r in store.rows()}:
        return 0  # nothing to run: no cluster, and no resume recorded that made no row
    in_process = workers == 0
    # a cluster that cannot start leaves no files
    client = None if in_process else _client(scheduler, workers, dashboard)
    try:
        done = store.start(spec, resume)
    except BaseException:
        _close(client, scheduler)
        raise
    todo = [t for t in trials if t.key not in done]
    if not todo:
        _close(client, scheduler)
        return 0
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(trials), initial=len(trials) - len(todo), unit="trial", file=sys.stderr,
                   desc="campaign", dynamic_ncols=True)
    ran = 0
    try:
        if client is None:
            rows: Iterator[dict[str, Any]] = (run_trial(t) for t in todo)
        else:
            from dask.distributed import as_completed

            futures = [client.submit(run_trial, t, pure=False) for t in todo]
            rows = (fut.result() for fut in as_completed(futures))
        for row in rows:
            store.append(row)
            ran += 1
            if on_row is not None:
                on_row(row)
            if bar is not None:
                bar.update(1)
                bar.set_postfix_str(f"last: {row['strategy']} {'ok' if row['success'] else 'FAIL'}")
    finally:
        if bar is not None:
            bar.close()
        _close(client, scheduler)
    return ran


def _close(client: Any, scheduler: str | None) -> None:
    if client is None:  # the trials ran in this process
        return
    cluster = getattr(client, "cluster", None)
    client.close()
    if cluster is not None and scheduler is None:
        cluster.close()


def load_spec(results: str | Path) -> CampaignSpec:
    """The spec stored beside a results file."""
    p = Path(results)
    if not p.exists():
        raise PegtubeError(f"{results} does not exist")
    return read_spec(p)


def find_trial(results: str | Path, trial: int, strategy: str, fault: str = "none") -> TrialSpec:
    """The TrialSpec of one stored trial (from the stored spec, not from the row)."""
    spec = load_spec(results)
    for t in make_trials(spec):
        if t.key == (trial, strategy, fault):
            return t
    raise PegtubeError(f"trial={trial} strategy={strategy!r} fault={fault!r} is not in this campaign "
                       f"(trials 0..{spec.trials - 1}, strategies {', '.join(spec.strategies)}, faults "
                       f"{', '.join(spec.faults)})")


def replay(results: str | Path, trial: int, strategy: str,
           fault: str = "none") -> tuple[dict[str, Any], dict[str, Any] | None]:
    """Run one stored trial again; returns (new row, stored row or None)."""
    r = replay_episode(results, trial, strategy, fault)
    return r.row, r.stored


class Replayed(NamedTuple):
    """A stored trial run again: its new row, the stored row (None if the file has none), the
    episode result and the trial."""

    row: dict[str, Any]
    stored: dict[str, Any] | None
    episode: Any
    trial: TrialSpec


def replay_episode(results: str | Path, trial: int, strategy: str, fault: str = "none",
                   video: str | None = None, recorder: Any = None, video_fps: int = 20) -> Replayed:
    """Run one stored trial again, optionally filmed (``video_fps`` frames per robot second) and
    logged (``recorder``)."""
    import time

    from pegtube.campaign.trial import episode, result_row

    t = find_trial(results, trial, strategy, fault)
    stored = next((r for r in ResultStore(results).rows() if row_key(r) == t.key), None)
    t0 = time.perf_counter()
    res = episode(t, video, recorder, video_fps)
    return Replayed(result_row(t, res, t0), stored, res, t)


def log_trials(results: str | Path, log_dir: Path, which: str = "failures",
               progress: Callable[[str], None] | None = None) -> list[tuple[Path, bool]]:
    """Replay stored trials with an MCAP log each: the failures (``which="failures"``) or all.

    A replay is the same episode (the cell is seeded): it is checked against its row, and the
    log is named ``<strategy>_<fault>_<trial>.mcap`` in ``log_dir``. Returns each log with whether
    its replay matched the row.
    """
    from pegtube.logs import EpisodeLog

    rows = [r for r in ResultStore(results).rows() if which == "all" or r["success"] is not True]
    out = []
    for k, r in enumerate(rows, 1):
        trial, strategy, fault = row_key(r)
        path = log_dir / f"{strategy}_{fault}_{trial}.mcap"
        with EpisodeLog(path, float(r["peg_radius_mm"])) as log:
            rep = replay_episode(results, trial, strategy, fault, recorder=log)
        ok = same_result(rep.row, r)
        out.append((path, ok))
        if progress is not None:
            progress(f"logged {k}/{len(rows)}: {path}" + ("" if ok else " (the replay differs from its row)"))
    return out


def same_result(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Whether two rows describe the same episode: every field within its tolerance
    (:mod:`pegtube.campaign.compare`; wall time aside)."""
    from pegtube.campaign.compare import compare_rows

    return not compare_rows(a, b)
