"""Recording of a run: chosen variables to CSV and Parquet, summary.json and manifest.json.

Rows stream to disk in blocks (CSV and Parquet written from one Arrow table per row group, by
pyarrow's C++ writers: the numbers are formatted in C, not in Python), so memory stays bounded
however long the run. The columns are handed to Arrow as raw buffers, which keeps pandas
(that ``pyarrow.array`` would import, a second or so) out of the process. Each column has its
variable's type: float64 (Real), int32 (Integer, Enumeration), bool (Boolean) and string
(String) in Parquet; in the CSV, Booleans are ``true``/``false`` and strings are quoted.
``summary.json`` keeps, per variable, its type and the max and min and the times they occur
(the last value, for a String). ``manifest.json`` records what
is needed to reproduce the run and is written even when the run fails (``write_manifest`` is
called from a ``finally``).

A run folder holds one run only: ``RunFolder`` has the files written into a private staging
folder inside it, and ``commit`` puts them in place of the previous run's files together, the
manifest last; a run that could not write all of its files is discarded, leaving the folder
as it was. JSON files are written atomically (``write_json_atomic``).
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import platform
import secrets
import shutil
import sys
import tempfile
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

PACKAGES = ("fmpy", "pythonfmu", "numpy", "scipy", "pandas", "pyarrow", "vbi-cosim")
MANIFEST = "manifest.json"
#: the files of one run, the manifest last: it is what tells a reader the run is complete
RUN_FILES = ("results.csv", "results.parquet", "summary.json", MANIFEST)
#: files made later from a run's files (``vbi plot``'s default figure): stale once it is replaced
DERIVED_FILES = ("plot.png",)
_STAGING = ".vbi-run-"


class Recorder:
    """Stream samples to ``<out>/results.csv`` and ``<out>/results.parquet``.

    Parameters
    ----------
    out_dir : Path
        Folder of the run (created).
    row_group : int
        Rows buffered before a Parquet row group is written.
    """

    def __init__(self, out_dir: Path, row_group: int = 2000) -> None:
        self.out_dir = Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.row_group = row_group
        self.names: list[str] = []
        self.units: list[str | None] = []
        self.types: list[str] = []
        self._numeric: list[int] = []  # columns that are numbers (not String)
        self._texts: list[int] = []  # String columns
        self._last_texts: list[str] = []
        self._broken = False  # a write failed: the files are not written to again
        self._rows: list[np.ndarray] = []  # buffered 2-D blocks, not yet in the Parquet file
        self._times: list[np.ndarray] = []
        self._buffered = 0
        self._csv = None
        self._writer = None
        self._parquet = None
        self._schema = None
        self.n_rows = 0
        self._max: np.ndarray | None = None
        self._min: np.ndarray | None = None
        self._t_max: np.ndarray | None = None
        self._t_min: np.ndarray | None = None

    def start(
        self, names: list[str], units: list[str | None], types: list[str] | None = None
    ) -> None:
        """Open the files and write the header; ``types`` are the variables' FMI types
        (Real, Integer, Boolean, String; default all Real)."""
        import pyarrow as pa

        self.names, self.units = list(names), list(units)
        self.types = list(types) if types is not None else ["Real"] * len(self.names)
        self._texts = [j for j, t in enumerate(self.types) if t == "String"]
        self._numeric = [j for j, t in enumerate(self.types) if t != "String"]
        self._last_texts = [""] * len(self._texts)
        self._csv = open(self.out_dir / "results.csv", "wb")
        header = io.StringIO()
        csv.writer(header, lineterminator="\n").writerow(["time"] + self.names)
        self._csv.write(header.getvalue().encode())
        self._writer = True
        self._schema = pa.schema(
            [("time", pa.float64())]
            + [(n, _arrow_type(t)) for n, t in zip(self.names, self.types, strict=True)]
        )
        n = len(self._numeric)
        self._max = np.full(n, -np.inf)
        self._min = np.full(n, np.inf)
        self._t_max = np.zeros(n)
        self._t_min = np.zeros(n)

    def sample(self, time: float, values: np.ndarray) -> None:
        """Append one row (values in the order of ``names``)."""
        row = np.asarray(values, dtype=object if self._texts else float)
        self.samples(np.array([time], dtype=float), row[None, :])

    def samples(self, times: np.ndarray, values: np.ndarray) -> None:
        """Append a block of rows: ``values[i]`` (in the order of ``names``) at ``times[i]``.

        ``values`` is a float array, or an object array when a String variable is recorded.
        The files and the summary are the same as from calling ``sample`` row by row.
        """
        times = np.asarray(times, dtype=float).reshape(-1)
        shape = (len(times), len(self.names))
        if self._texts:
            block = np.asarray(values, dtype=object).reshape(shape)
            numbers = block[:, self._numeric].astype(float)
            if len(times):
                self._last_texts = [str(v) for v in block[-1, self._texts]]
        else:
            block = numbers = np.asarray(values, dtype=float).reshape(shape)
        if not len(times):
            return
        # first time of the extreme, as row by row (NaN never is one)
        high = np.where(np.isnan(numbers), -np.inf, numbers)
        at = np.argmax(high, axis=0)
        best = high[at, np.arange(numbers.shape[1])]
        up = best > self._max
        self._max[up], self._t_max[up] = best[up], times[at[up]]
        low = np.where(np.isnan(numbers), np.inf, numbers)
        at = np.argmin(low, axis=0)
        best = low[at, np.arange(numbers.shape[1])]
        down = best < self._min
        self._min[down], self._t_min[down] = best[down], times[at[down]]
        self._times.append(times)
        self._rows.append(block)
        self._buffered += len(times)
        self.n_rows += len(times)
        if self._buffered >= self.row_group:
            self._flush(whole_groups=True)

    def _flush(self, whole_groups: bool = False) -> None:
        """Write the buffered rows as row groups of ``row_group`` rows (the rest with
        ``whole_groups=False``); flush the CSV file too."""
        import pyarrow as pa
        import pyarrow.csv as pa_csv
        import pyarrow.parquet as pq

        if not self._buffered or self._broken:
            return
        times, block = np.concatenate(self._times), np.vstack(self._rows)
        n = len(times) // self.row_group * self.row_group if whole_groups else len(times)
        types = ["Real"] + self.types
        try:
            for lo in range(0, n, self.row_group):
                hi = min(lo + self.row_group, n)
                columns = [times[lo:hi]] + [block[lo:hi, j] for j in range(block.shape[1])]
                arrays = [_arrow_column(c, t) for c, t in zip(columns, types, strict=True)]
                table = pa.Table.from_arrays(arrays, schema=self._schema)
                with _naming(self.out_dir / "results.parquet"):
                    if self._parquet is None:
                        self._parquet = pq.ParquetWriter(
                            self.out_dir / "results.parquet", self._schema
                        )
                    self._parquet.write_table(table)
                with _naming(self.out_dir / "results.csv"):
                    pa_csv.write_csv(table, self._csv, pa_csv.WriteOptions(include_header=False))
            self._times, self._rows = [times[n:]], [block[n:]]
            self._buffered = len(times) - n
            with _naming(self.out_dir / "results.csv"):
                self._csv.flush()
        except BaseException:
            # a writer that failed (a full disk) is left in a state that fails again with
            # another error: the run folder is discarded, nothing more is written
            self._broken = True
            raise

    def close(self, status: str) -> None:
        """Flush and close the files, write summary.json (also after a failure).

        The files are closed even when a write fails (a full disk): the error is raised after.
        """
        if self._writer is None:
            return
        self._writer = None
        if self._broken:  # a write failed and was raised: close what can be closed, quietly
            for close in (getattr(self._parquet, "close", None), self._csv.close):
                try:
                    if close is not None:
                        close()
                except Exception:  # noqa: BLE001 - the first failure is the one reported
                    pass
            return
        try:
            self._flush()
        finally:
            try:
                if self._parquet is not None and not self._broken:
                    with _naming(self.out_dir / "results.parquet"):
                        self._parquet.close()
            finally:
                with _naming(self.out_dir / "results.csv"):
                    self._csv.close()
        summary = {"status": status, "samples": self.n_rows, "variables": {}}
        if self.n_rows:
            for k, j in enumerate(self._numeric):
                summary["variables"][self.names[j]] = _extremes(
                    self.types[j], self.units[j],
                    self._max[k], self._t_max[k], self._min[k], self._t_min[k],
                )  # fmt: skip
            for k, j in enumerate(self._texts):
                summary["variables"][self.names[j]] = {
                    "unit": self.units[j], "type": "String", "last": self._last_texts[k]
                }  # fmt: skip
            summary["variables"] = {n: summary["variables"][n] for n in self.names}
        write_json_atomic(self.out_dir / "summary.json", summary, sort_keys=False, indent=2)


@contextmanager
def _naming(path: Path) -> Iterator[None]:
    """Give an OSError of a write (a full disk) the name of the file it was writing."""
    try:
        yield
    except OSError as exc:
        if exc.filename is not None:
            raise
        raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from exc


def _extremes(
    vtype: str, unit: str | None, high: float, t_high: float, low: float, t_low: float
) -> dict[str, Any]:
    """The summary of a numeric variable: its max and min (in its type) and when."""
    if vtype == "Boolean":
        return {"unit": unit, "type": vtype, "max": bool(high), "time_of_max": float(t_high),
                "min": bool(low), "time_of_min": float(t_low)}  # fmt: skip
    cast = int if vtype == "Integer" else float

    def value(x: float) -> Any:
        return cast(x) if math.isfinite(x) else None

    return {
        "unit": unit,
        "type": vtype,
        "max": value(high),
        "time_of_max": float(t_high),
        "min": value(low),
        "time_of_min": float(t_low),
        "max_abs": value(max(abs(high), abs(low))),
    }


def _arrow_type(vtype: str) -> Any:
    """The Arrow type of the column of a variable of FMI type ``vtype``."""
    import pyarrow as pa

    return {"Real": pa.float64, "Integer": pa.int32, "Boolean": pa.bool_,
            "String": pa.string}[vtype]()  # fmt: skip


def _arrow_column(values: np.ndarray, vtype: str = "Real") -> Any:
    """An Arrow array of ``values`` in the type of its variable, over a copy (raw buffers:
    no pandas import). Integer and Boolean values come as floats (or objects), exact."""
    import pyarrow as pa

    n = len(values)
    if vtype == "String":
        encoded = [str(v).encode("utf-8") for v in values]
        offsets = np.zeros(n + 1, dtype=np.int32)
        offsets[1:] = np.cumsum([len(b) for b in encoded])
        buffers = [None, pa.py_buffer(offsets), pa.py_buffer(b"".join(encoded))]
        return pa.Array.from_buffers(pa.string(), n, buffers)
    if vtype == "Integer":
        data = np.ascontiguousarray(np.asarray(values, dtype=float), dtype=np.int32)
        return pa.Array.from_buffers(pa.int32(), n, [None, pa.py_buffer(data)])
    if vtype == "Boolean":
        bits = np.packbits(np.asarray(values, dtype=float) != 0, bitorder="little")
        return pa.Array.from_buffers(pa.bool_(), n, [None, pa.py_buffer(bits)])
    data = np.ascontiguousarray(values, dtype=float)
    return pa.Array.from_buffers(pa.float64(), n, [None, pa.py_buffer(data)])


def write_json_atomic(
    path: Path, data: Mapping[str, Any], *, sort_keys: bool = True, indent: int = 1
) -> None:
    """Write ``data`` to ``path`` so that a reader sees the old file or the whole new one.

    A temporary file beside it, fsynced, then renamed; on any failure (a full disk) it is
    removed and the error raised.
    """
    path = Path(path)
    # a fresh name (not mkstemp, whose files are private: the usual umask should apply)
    tmp = path.with_name(f".{path.name}.{os.getpid()}-{secrets.token_hex(4)}.tmp")
    try:
        with open(tmp, "x") as f:
            json.dump(data, f, sort_keys=sort_keys, indent=indent, allow_nan=True, default=str)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def file_hash(path: Path) -> str:
    """SHA-256 of a file's content."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def package_versions() -> dict[str, str]:
    """Versions of the packages a result depends on."""
    versions = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def write_manifest(out_dir: Path, **fields: Any) -> Path:
    """``manifest.json``: hashes of the SSP and FMUs, parameters, seeds, versions, command."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    manifest = {
        "command": sys.argv,
        "packages": package_versions(),
        "platform": platform.platform(),
    }
    manifest.update(fields)
    path = out_dir / MANIFEST
    write_json_atomic(path, manifest, sort_keys=False, indent=2)
    return path


class RunFolder:
    """The folder of one run, written as one piece.

    The run writes into ``staging``, a private folder inside ``out``. ``commit()`` then puts
    the staged files in place of the previous run's: the old manifest goes first (a folder
    without one holds no finished run), then each data file is replaced, or removed if this
    run has none, then the new manifest. ``discard()`` drops the staging folder and leaves
    ``out`` as it was. Staging folders of runs that were killed are removed by the next run.
    """

    def __init__(self, out: Path) -> None:
        self.out = Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        for stale in self.out.glob(_STAGING + "*"):
            if not _alive(stale.name[len(_STAGING) :].split("-")[0]):
                shutil.rmtree(stale, ignore_errors=True)
        self.staging = Path(tempfile.mkdtemp(prefix=f"{_STAGING}{os.getpid()}-", dir=self.out))

    def holds_run(self) -> bool:
        """Whether ``out`` holds the files of an earlier run."""
        return (self.out / MANIFEST).is_file()

    def files(self) -> dict[str, int]:
        """Size in bytes of each staged data file (what the manifest lists)."""
        return {
            name: (self.staging / name).stat().st_size
            for name in RUN_FILES
            if name != MANIFEST and (self.staging / name).is_file()
        }

    def commit(self) -> None:
        """Replace the previous run's files by the staged ones (the manifest must be staged)."""
        if not (self.staging / MANIFEST).is_file():
            raise FileNotFoundError(f"{self.staging / MANIFEST}: no manifest staged")
        (self.out / MANIFEST).unlink(missing_ok=True)
        for name in RUN_FILES[:-1] + DERIVED_FILES:
            staged = self.staging / name
            if staged.is_file():
                os.replace(staged, self.out / name)
            else:
                (self.out / name).unlink(missing_ok=True)
        os.replace(self.staging / MANIFEST, self.out / MANIFEST)
        self.discard()

    def discard(self) -> None:
        """Remove the staging folder and what is in it."""
        shutil.rmtree(self.staging, ignore_errors=True)


def _alive(pid: str) -> bool:
    try:
        os.kill(int(pid), 0)
    except (ValueError, ProcessLookupError):
        return False
    except PermissionError:
        return True  # someone else's process
    return True


class MemoryRecorder:
    """Keep samples in memory (for tests and short studies): ``.times``, ``.data[name]``.

    Numbers (Real, Integer, Boolean) are float arrays, String variables arrays of ``str``.
    """

    def __init__(self) -> None:
        self.names: list[str] = []
        self.units: list[str | None] = []
        self.types: list[str] = []
        self.times: list[float] = []
        self._rows: list[np.ndarray] = []
        self._dtype: Any = float
        self.status: str | None = None

    def start(
        self, names: list[str], units: list[str | None], types: list[str] | None = None
    ) -> None:
        self.names, self.units = list(names), list(units)
        self.types = list(types) if types is not None else ["Real"] * len(self.names)
        self._dtype = object if "String" in self.types else float

    def sample(self, time: float, values: np.ndarray) -> None:
        self.times.append(float(time))
        self._rows.append(np.array(values, dtype=self._dtype))

    def samples(self, times: np.ndarray, values: np.ndarray) -> None:
        """Append a block of rows, as ``Recorder.samples``."""
        times = np.asarray(times, dtype=float).reshape(-1)
        self.times.extend(times.tolist())
        block = np.array(values, dtype=self._dtype).reshape(len(times), len(self.names))
        self._rows.extend(block)

    def close(self, status: str) -> None:
        self.status = status

    @property
    def data(self) -> dict[str, np.ndarray]:
        """{name: values over time}."""
        shape = (0, len(self.names))
        block = np.vstack(self._rows) if self._rows else np.zeros(shape, dtype=self._dtype)
        if self._dtype is float:
            return {n: block[:, j] for j, n in enumerate(self.names)}
        return {
            n: block[:, j] if t == "String" else block[:, j].astype(float)
            for j, (n, t) in enumerate(zip(self.names, self.types, strict=True))
        }
