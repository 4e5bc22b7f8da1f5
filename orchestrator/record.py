"""Recording of a run: chosen variables to CSV and Parquet, summary.json and manifest.json.

Rows stream to disk in blocks (CSV and Parquet written from one Arrow table per row group, by
pyarrow's C++ writers: the numbers are formatted in C, not in Python), so memory stays bounded
however long the run. The columns are handed to Arrow as raw buffers, which keeps pandas
(that ``pyarrow.array`` would import, a second or so) out of the process. ``summary.json``
keeps, per variable, the max and min and the times they occur. ``manifest.json`` records what
is needed to reproduce the run and is written even when the run fails (``write_manifest`` is
called from a ``finally``).
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import platform
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

PACKAGES = ("fmpy", "pythonfmu", "numpy", "scipy", "pandas", "pyarrow", "vbi-cosim")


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
        self._rows: list[np.ndarray] = []
        self._times: list[np.ndarray] = []
        self._buffered = 0
        self._csv: Any = None
        self._writer: Any = None
        self._parquet = None
        self._schema = None
        self.n_rows = 0
        self._max: np.ndarray | None = None
        self._min: np.ndarray | None = None
        self._t_max: np.ndarray | None = None
        self._t_min: np.ndarray | None = None

    def start(self, names: list[str], units: list[str | None]) -> None:
        """Open the files and write the header."""
        import pyarrow as pa

        self.names, self.units = list(names), list(units)
        self._csv = open(self.out_dir / "results.csv", "wb")
        header = io.StringIO()
        csv.writer(header, lineterminator="\n").writerow(["time"] + self.names)
        self._csv.write(header.getvalue().encode())
        self._writer = True
        self._schema = pa.schema([("time", pa.float64())] + [(n, pa.float64()) for n in names])
        n = len(names)
        self._max = np.full(n, -np.inf)
        self._min = np.full(n, np.inf)
        self._t_max = np.zeros(n)
        self._t_min = np.zeros(n)

    def sample(self, time: float, values: np.ndarray) -> None:
        """Append one row (values in the order of ``names``)."""
        self.samples(np.array([time], dtype=float), np.asarray(values, dtype=float)[None, :])

    def samples(self, times: np.ndarray, values: np.ndarray) -> None:
        """Append a block of rows: ``values`` (n_rows, n_names) at ``times`` (n_rows,)."""
        if len(times) == 0:
            return
        self._times.append(np.array(times, dtype=float))
        self._rows.append(np.array(values, dtype=float))
        if values.size:
            top, bottom = values.max(axis=0), values.min(axis=0)
            up, down = top > self._max, bottom < self._min
            self._t_max[up] = times[values.argmax(axis=0)][up]
            self._t_min[down] = times[values.argmin(axis=0)][down]
            self._max[up], self._min[down] = top[up], bottom[down]
        self.n_rows += len(times)
        self._buffered += len(times)
        if self._buffered >= self.row_group:
            self._flush()

    def _flush(self) -> None:
        import pyarrow as pa
        import pyarrow.csv as pa_csv
        import pyarrow.parquet as pq

        if not self._rows:
            return
        block = np.vstack(self._rows)
        columns = [np.concatenate(self._times)] + [block[:, j] for j in range(block.shape[1])]
        arrays = [_arrow_column(c) for c in columns]
        table = pa.Table.from_arrays(arrays, schema=self._schema)
        if self._parquet is None:
            self._parquet = pq.ParquetWriter(self.out_dir / "results.parquet", self._schema)
        self._parquet.write_table(table)
        pa_csv.write_csv(table, self._csv, pa_csv.WriteOptions(include_header=False))
        self._rows, self._times, self._buffered = [], [], 0
        self._csv.flush()

    def close(self, status: str) -> None:
        """Flush and close the files, write summary.json (also after a failure)."""
        if self._writer is None:
            return
        self._flush()
        if self._parquet is not None:
            self._parquet.close()
        self._csv.close()
        self._writer = None
        summary = {"status": status, "samples": self.n_rows, "variables": {}}
        for j, name in enumerate(self.names):
            if self.n_rows == 0:
                continue
            summary["variables"][name] = {
                "unit": self.units[j],
                "max": _json_number(self._max[j]),
                "time_of_max": float(self._t_max[j]),
                "min": _json_number(self._min[j]),
                "time_of_min": float(self._t_min[j]),
                "max_abs": _json_number(max(abs(self._max[j]), abs(self._min[j]))),
            }
        _write_json(self.out_dir / "summary.json", summary)


def _arrow_column(values: np.ndarray) -> Any:
    """A float64 Arrow array over a copy of ``values`` (raw buffers: no pandas import)."""
    import pyarrow as pa

    data = np.ascontiguousarray(values, dtype=float)
    return pa.Array.from_buffers(pa.float64(), len(data), [None, pa.py_buffer(data)])


def _json_number(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _write_json(path: Path, data: dict) -> None:
    """Write atomically: a reader never sees half a file."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=False, default=str))
    os.replace(tmp, path)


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
    path = out_dir / "manifest.json"
    _write_json(path, manifest)
    return path


class MemoryRecorder:
    """Keep samples in memory (for tests and short studies): ``.times``, ``.data[name]``."""

    def __init__(self) -> None:
        self.names: list[str] = []
        self.units: list[str | None] = []
        self.times: list[float] = []
        self._rows: list[np.ndarray] = []
        self.status: str | None = None

    def start(self, names: list[str], units: list[str | None]) -> None:
        self.names, self.units = list(names), list(units)

    def sample(self, time: float, values: np.ndarray) -> None:
        self.times.append(float(time))
        self._rows.append(np.array(values, dtype=float))

    def samples(self, times: np.ndarray, values: np.ndarray) -> None:
        """Append a block of rows (n_rows, n_names) at ``times``."""
        self.times.extend(float(t) for t in times)
        self._rows.extend(np.array(values, dtype=float))

    def close(self, status: str) -> None:
        self.status = status

    @property
    def data(self) -> dict[str, np.ndarray]:
        """{name: values over time}."""
        block = np.vstack(self._rows) if self._rows else np.zeros((0, len(self.names)))
        return {n: block[:, j] for j, n in enumerate(self.names)}
