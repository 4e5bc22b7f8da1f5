"""Many independent runs, serial or on a Dask cluster, each written atomically, resumable.

This file owns the generic sweep: it knows nothing about bridges. A *case* is any picklable
object with a ``case_id`` (a string usable as a file name) and ``to_dict()`` (its JSON-able
description); a *case function* ``fn(case, workdir) -> dict`` computes one case and returns its
results, writing nothing that must survive (``workdir`` is a private scratch folder, deleted
afterwards). The sweep

- writes each finished case as ``<out>/cases/<case_id>.json`` from the client process only
  (temporary file, fsync, ``os.replace``), with a SHA-256 checksum of its content, so a reader
  never sees half a file and a damaged one is detected;
- on a new start skips every case whose file is valid and was computed by the same code (the
  sweep's ``version``, a digest of what computes a case), moves damaged ones aside to
  ``cases/corrupt/`` and stale ones (another version) to ``cases/stale/`` and computes them
  again, and removes temporary files left by a kill;
- runs the cases in this process (``serial=True``), on a ``LocalCluster`` (one thread per worker
  process) or on an existing scheduler; a case whose worker dies is re-run by the scheduler
  (up to ``distributed.scheduler.allowed-failures`` times), and since only the client writes,
  results are neither lost nor duplicated;
- records a case function's exception as ``cases/<case_id>.error.json`` (not a result: the case
  runs again next time) and goes on with the others.

The numbers are the same serially and on Dask because the case function is a pure function of
the case (the seeds are derived from it, see ``orchestrator.studies.grid.CaseSpec``), and JSON
keeps floats exactly (shortest round-trip repr).
"""

from __future__ import annotations

import argparse
import datetime as dt
import hashlib
import importlib
import json
import logging
import os
import shutil
import socket
import tempfile
import time
import traceback
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from orchestrator.errors import VbiError
from orchestrator.record import write_json_atomic

SCHEMA = "vbi.sweep.case/1"
CASES_DIR = "cases"


class Case(Protocol):
    """What the sweep needs of a case."""

    @property
    def case_id(self) -> str: ...

    def to_dict(self) -> dict[str, Any]: ...


CaseFunction = Callable[[Any, Path], Mapping[str, Any]]


# ------------------------------------------------------------------------------ JSON, checksum
def to_jsonable(value: Any, where: str = "result") -> Any:
    """Plain JSON types from numpy scalars/arrays, tuples, Paths; TypeError names the key."""
    if isinstance(value, Mapping):
        out = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise TypeError(f"sweep: {where} has a non-string key {k!r}")
            out[k] = to_jsonable(v, f"{where}[{k!r}]")
        return out
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist(), where)
    if isinstance(value, list | tuple):
        return [to_jsonable(v, where) for v in value]
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return float(value)
    if value is None or isinstance(value, str):
        return value
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"sweep: {where} = {value!r} ({type(value).__name__}) is not JSON data")


def canonical_json(data: Any) -> str:
    """The one text a checksum is taken of: sorted keys, no spaces, exact floats."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=True)


def checksum(record: Mapping[str, Any]) -> str:
    """SHA-256 of a record's canonical JSON, its own ``checksum`` field left out."""
    body = {k: v for k, v in record.items() if k != "checksum"}
    return "sha256:" + hashlib.sha256(canonical_json(body).encode()).hexdigest()


def case_path(out_dir: Path, case_id: str) -> Path:
    """Where a finished case lives."""
    return Path(out_dir) / CASES_DIR / f"{case_id}.json"


def make_record(case: Case, outcome: Mapping[str, Any], version: str = "") -> dict[str, Any]:
    """The content of a case file, checksum included; ``version`` names the code that
    computed it."""
    record = {
        "schema": SCHEMA,
        "case_id": case.case_id,
        "case": to_jsonable(case.to_dict(), "case"),
        "version": version,
        "result": outcome["result"],
        "meta": outcome.get("meta", {}),
    }
    record["checksum"] = checksum(record)
    return record


def verify_record(path: Path, case: Case | None = None) -> tuple[dict | None, str | None]:
    """Read a case file: ``(record, None)`` if valid, ``(None, reason)`` if damaged or if it
    describes another case (its version is checked by ``is_stale``)."""
    try:
        record = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        return None, f"unreadable ({type(exc).__name__}: {exc})"
    if not isinstance(record, dict) or record.get("schema") != SCHEMA:
        return None, f"not a {SCHEMA} record"
    if record.get("checksum") != checksum(record):
        return None, "checksum does not match the content"
    if record.get("case_id") != Path(path).stem:
        return None, f"case_id {record.get('case_id')!r} does not match the file name"
    if case is not None and record.get("case") != to_jsonable(case.to_dict(), "case"):
        return None, "stored case description differs from the planned case"
    return record, None


def is_stale(record: Mapping[str, Any], version: str) -> str | None:
    """Why a valid record cannot be reused by a sweep of ``version`` (None: it can)."""
    stored = record.get("version", "")
    if stored == version:
        return None
    return f"computed by other code (version {stored[:12] or 'none'}, now {version[:12]})"


def load_records(out_dir: Path) -> dict[str, dict]:
    """Every valid case record under ``out_dir/cases`` by case_id (damaged ones skipped)."""
    records = {}
    for path in sorted((Path(out_dir) / CASES_DIR).glob("*.json")):
        if path.name.endswith(".error.json"):
            continue
        record, _ = verify_record(path)
        if record is not None:
            records[record["case_id"]] = record
    return records


# ------------------------------------------------------------------------------ one case
def resolve_function(fn: CaseFunction | str) -> CaseFunction:
    """A callable, or ``"package.module:attribute"`` imported here (on the worker)."""
    if callable(fn):
        return fn
    module, _, attr = str(fn).partition(":")
    if not module or not attr:
        raise VbiError(f"sweep: case function {fn!r} is not of the form 'package.module:name'")
    try:
        obj = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as exc:
        raise VbiError(f"sweep: case function {fn!r} cannot be imported ({exc})") from exc
    if not callable(obj):
        raise VbiError(f"sweep: case function {fn!r} is not callable")
    return obj


def function_name(fn: CaseFunction | str) -> str:
    """``module:qualname`` of a case function, for the records."""
    if isinstance(fn, str):
        return fn
    inner = getattr(fn, "func", fn)  # functools.partial
    return f"{getattr(inner, '__module__', '?')}:{getattr(inner, '__qualname__', repr(inner))}"


def execute_case(fn: CaseFunction | str, case: Case) -> dict[str, Any]:
    """Run one case (in a worker or here); never raises for the case function's own errors."""
    started = dt.datetime.now(dt.UTC).isoformat(timespec="seconds")
    t0 = time.perf_counter()
    meta = {"host": socket.gethostname(), "pid": os.getpid(), "started": started}
    try:
        func = resolve_function(fn)
        with tempfile.TemporaryDirectory(prefix=f"vbi-case-{case.case_id}-") as tmp:
            result = func(case, Path(tmp))
        if not isinstance(result, Mapping):
            raise TypeError(
                f"case function returned {type(result).__name__}, not a dict of results"
            )
        result = to_jsonable(result)
    except Exception as exc:  # noqa: BLE001 - a failing case is reported, the sweep goes on
        meta["wall_time_s"] = time.perf_counter() - t0
        return {
            "status": "error",
            "error": f"{type(exc).__name__}: {exc}".splitlines()[0],
            "traceback": traceback.format_exc(),
            "meta": meta,
        }
    meta["wall_time_s"] = time.perf_counter() - t0
    return {"status": "ok", "result": result, "meta": meta}


# ------------------------------------------------------------------------------ the sweep
@dataclass
class SweepReport:
    """What a sweep did. Case ids in the order of the planned cases."""

    out_dir: Path
    planned: list[str]
    computed: list[str] = field(default_factory=list)
    reused: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    corrupt: dict[str, str] = field(default_factory=dict)
    stale: dict[str, str] = field(default_factory=dict)
    wall_time_s: float = 0.0
    mode: str = "serial"
    version: str = ""

    @property
    def complete(self) -> bool:
        """Every planned case has a valid result on disk."""
        return not self.failed and len(self.computed) + len(self.reused) == len(self.planned)

    def records(self) -> list[dict]:
        """The valid records of the planned cases, in plan order (failed ones left out)."""
        out = []
        for cid in self.planned:
            record, _ = verify_record(case_path(self.out_dir, cid))
            if record is not None:
                out.append(record)
        return out

    def as_dict(self) -> dict[str, Any]:
        """JSON summary (``sweep.json``)."""
        return {
            "out_dir": str(self.out_dir),
            "mode": self.mode,
            "planned": len(self.planned),
            "computed": self.computed,
            "reused": len(self.reused),
            "failed": self.failed,
            "corrupt": self.corrupt,
            "stale": self.stale,
            "version": self.version,
            "wall_time_s": self.wall_time_s,
        }


class _Progress:
    """Cases done / running / failed and the time left, on a tqdm bar (or silent)."""

    def __init__(self, total: int, reused: int, enabled: bool, desc: str) -> None:
        self.bar = None
        self.failed = 0
        self.running = 0
        if enabled and total:
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=desc, unit="case", dynamic_ncols=True)
            self.bar.set_postfix_str(self._postfix(reused))
        self.reused = reused

    def _postfix(self, reused: int) -> str:
        return f"running {self.running}, failed {self.failed}, reused {reused}"

    def update(self, done: int = 0, failed: int = 0, running: int | None = None) -> None:
        self.failed += failed
        if running is not None:
            self.running = running
        if self.bar is not None:
            self.bar.set_postfix_str(self._postfix(self.reused), refresh=False)
            self.bar.update(done + failed)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _scan(
    out_dir: Path, cases: Sequence[Case], version: str, log: logging.Logger
) -> tuple[list, list, dict, dict]:
    """Split the plan into finished cases and cases to run; move damaged and stale files
    aside (``cases/corrupt/``, ``cases/stale/``)."""
    cases_dir = Path(out_dir) / CASES_DIR
    for stray in cases_dir.glob(".*.tmp"):
        stray.unlink(missing_ok=True)  # a write interrupted by a kill: never a result
    done, todo, corrupt, stale = [], [], {}, {}
    for case in cases:
        path = case_path(out_dir, case.case_id)
        if not path.exists():
            todo.append(case)
            continue
        record, reason = verify_record(path, case)
        why_stale = is_stale(record, version) if record is not None else None
        if record is not None and why_stale is None:
            done.append(case.case_id)
            continue
        kind = "corrupt" if record is None else "stale"
        (corrupt if record is None else stale)[case.case_id] = reason or why_stale
        aside = cases_dir / kind
        aside.mkdir(exist_ok=True)
        stamp = dt.datetime.now().strftime("%Y%m%d-%H%M%S")
        shutil.move(str(path), aside / f"{path.name}.{stamp}")
        if record is None:
            log.warning("sweep: case %s: %s; moved to %s, computing it again", path, reason, aside)
        todo.append(case)
    return done, todo, corrupt, stale


def _store(out_dir: Path, case: Case, outcome: Mapping[str, Any], report: SweepReport) -> bool:
    """Write one outcome (result or error file); True if it was a result."""
    error_file = Path(out_dir) / CASES_DIR / f"{case.case_id}.error.json"
    if outcome.get("status") == "ok":
        record = make_record(case, outcome, report.version)
        write_json_atomic(case_path(out_dir, case.case_id), record)
        error_file.unlink(missing_ok=True)
        report.computed.append(case.case_id)
        return True
    message = outcome.get("error", "unknown error")
    write_json_atomic(
        error_file,
        {"case_id": case.case_id, "case": to_jsonable(case.to_dict(), "case"), **outcome},
    )
    report.failed[case.case_id] = message
    return False


def run_sweep(
    cases: Iterable[Case],
    fn: CaseFunction | str,
    out_dir: Path,
    *,
    serial: bool = False,
    scheduler: str | None = None,
    n_workers: int | None = None,
    progress: bool = True,
    desc: str = "cases",
    logger: logging.Logger | None = None,
    version: str = "",
) -> SweepReport:
    """Compute every case not yet finished under ``out_dir`` and write each as it finishes.

    Parameters
    ----------
    cases : iterable of Case
        The plan; case ids must be unique.
    fn : callable or str
        ``fn(case, workdir) -> dict`` or its import string ``"module:name"`` (the string form
        is imported in each worker, the callable is pickled to it).
    out_dir : Path
        Folder of the sweep; results go to ``out_dir/cases/``.
    serial : bool
        Run in this process, one case after the other (no Dask).
    scheduler : str or None
        Address of an existing Dask scheduler; None starts a ``LocalCluster``.
    n_workers : int or None
        Worker processes of the local cluster (default: the CPU count).
    progress : bool
        Show a progress bar on stderr.
    version : str
        A digest of the code that computes a case: a stored case of another version is
        computed again (``SweepReport.stale`` says which and why).

    Returns
    -------
    SweepReport
        Which cases were computed, reused, failed, found damaged.
    """
    log = logger or logging.getLogger("vbi.sweep")
    try:  # before anything is written: a bad option is one line, not a hang
        if n_workers is not None:
            worker_count(str(n_workers))
        if scheduler is not None:
            scheduler_address(scheduler)
    except argparse.ArgumentTypeError as exc:
        option = "--workers" if "worker" in str(exc) else "--scheduler"
        raise VbiError(f"{option} {exc}") from None
    cases = list(cases)
    ids = [c.case_id for c in cases]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        raise VbiError(f"sweep: case ids are not unique: {', '.join(dup[:5])}")
    out_dir = Path(out_dir)
    (out_dir / CASES_DIR).mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    done, todo, corrupt, stale = _scan(out_dir, cases, version, log)
    mode = "serial" if serial else (f"dask {scheduler}" if scheduler else "dask local")
    report = SweepReport(
        out_dir, ids, reused=done, corrupt=corrupt, stale=stale, mode=mode, version=version
    )
    bar = _Progress(len(todo), len(done), progress, desc)
    try:
        if todo and serial:
            for case in todo:
                bar.update(running=1)
                ok = _store(out_dir, case, execute_case(fn, case), report)
                bar.update(done=int(ok), failed=int(not ok), running=0)
        elif todo:
            _run_dask(todo, fn, out_dir, scheduler, n_workers, report, bar)
    finally:
        bar.close()
        report.wall_time_s = time.perf_counter() - t0
        write_json_atomic(out_dir / "sweep.json", {**report.as_dict(), "fn": function_name(fn)})
    # keep the plan order, whatever order the cases finished in
    order = {cid: i for i, cid in enumerate(ids)}
    report.computed.sort(key=order.__getitem__)
    for cid, message in report.failed.items():
        log.warning("sweep: case %s failed: %s", cid, message)
    return report


def _run_dask(
    todo: list[Case],
    fn: CaseFunction | str,
    out_dir: Path,
    scheduler: str | None,
    n_workers: int | None,
    report: SweepReport,
    bar: _Progress,
) -> None:
    """Submit the cases to a cluster and store each outcome as it arrives."""
    import uuid

    from distributed import Client, LocalCluster, wait

    cluster = None
    if scheduler:
        client = _connect(scheduler)
    else:
        n = n_workers or os.cpu_count() or 1
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.ERROR,
        )
        client = Client(cluster)
    run = uuid.uuid4().hex[:8]
    pending: dict = {}
    try:
        pending = {
            client.submit(
                execute_case, fn, case, key=f"case-{case.case_id}-{run}", pure=False
            ): case
            for case in todo
        }
        while pending:
            try:
                finished = wait(list(pending), timeout=0.5, return_when="FIRST_COMPLETED").done
            except TimeoutError:
                finished = set()
            for fut in finished:
                case = pending.pop(fut)
                try:
                    outcome = fut.result()
                except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker after retries
                    outcome = {"status": "error", "error": f"{type(exc).__name__}: {exc}"}
                ok = _store(out_dir, case, outcome, report)
                bar.update(done=int(ok), failed=int(not ok))
            bar.update(running=_running(client, len(pending)))
    finally:
        for fut in pending:
            fut.cancel()
        client.close()
        if cluster is not None:
            cluster.close()


# ------------------------------------------------------------------------------ cluster options
#: seconds to wait for a scheduler to answer (distributed's own default is 30 s)
CONNECT_TIMEOUT = 10.0


def worker_count(text: str) -> int:
    """A number of local worker processes, >= 1: an argparse ``type=`` (``--workers``)."""
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1 or str(text).strip() != str(n):
        raise argparse.ArgumentTypeError(f"{text!r}: the number of worker processes must be >= 1")
    return n


def scheduler_address(text: str) -> str:
    """The address of a Dask scheduler that answers, such as ``tcp://host:8786`` or
    ``host:8786``: an argparse ``type=`` (``--scheduler``), so that a wrong one stops a command
    before it starts any work. A TCP address is tried with a plain connection (refused at
    once, or ``CONNECT_TIMEOUT``); other schemes are checked for their form only."""
    from distributed.comm import parse_address
    from distributed.comm.registry import backends

    address = text.strip()
    problem = None
    try:
        scheme, location = parse_address(address, strict=False)
        if scheme not in backends:
            problem = f"unknown scheme {scheme!r} (one of {', '.join(sorted(backends))})"
        elif scheme in ("tcp", "tls", "ws", "wss"):
            host_port = _host_port(location)
            if scheme == "tcp":
                why = _no_scheduler_at(address, host_port)
                if why:
                    raise argparse.ArgumentTypeError(
                        f"{text!r}: no Dask scheduler answers there ({why}); start one "
                        "(`dask scheduler`) or leave --scheduler out for a local cluster"
                    )
    except (ValueError, TypeError) as exc:
        problem = str(exc)
    if problem:
        raise argparse.ArgumentTypeError(
            f"{text!r}: not a Dask scheduler address such as tcp://host:8786 ({problem})"
        )
    return address


def _no_scheduler_at(address: str, host_port: tuple[str, int]) -> str | None:
    """Why nothing at a TCP address speaks Dask's protocol, or None if something does."""
    import asyncio

    from distributed.comm import connect

    try:  # a refused connection fails here at once; distributed would retry until its timeout
        socket.create_connection(host_port, timeout=CONNECT_TIMEOUT).close()
    except OSError as exc:
        return exc.strerror or str(exc) or type(exc).__name__

    async def handshake() -> None:
        comm = await connect(address, timeout=CONNECT_TIMEOUT)
        await comm.close()

    try:
        asyncio.run(handshake())
    except OSError as exc:
        return " ".join(str(exc).split()) or type(exc).__name__
    except Exception:  # noqa: BLE001 - whatever answers there, it does not speak Dask
        return "something answers, but not as a Dask scheduler"
    return None


def _host_port(location: str) -> tuple[str, int]:
    from distributed.comm.addressing import parse_host_port

    host, port = parse_host_port(location)
    if not host or not 0 < int(port) < 65536:
        raise ValueError(f"no host, or port {port} out of 1..65535")
    return host, int(port)


def _connect(scheduler: str) -> Any:
    """A Client of the scheduler at ``scheduler`` (checked by ``run_sweep``), or VbiError."""
    from distributed import Client

    try:
        return Client(scheduler, timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError) as exc:
        why = " ".join(str(exc).split()) or type(exc).__name__
        raise VbiError(f"--scheduler {scheduler}: no Dask scheduler answers ({why})") from None


def _running(client: Any, pending: int) -> int:
    """Cases being computed now: tasks on workers, at most one per worker thread."""
    try:
        nthreads = client.nthreads()
        processing = client.processing()
    except Exception:  # noqa: BLE001 - a progress figure is not worth failing the sweep
        return 0
    busy = sum(min(len(processing.get(w, ())), n) for w, n in nthreads.items())
    return min(busy, pending)
