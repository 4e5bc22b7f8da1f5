"""Figures of a run folder: recorded variables against time (matplotlib, Agg backend)."""

from __future__ import annotations

import json
import os
from pathlib import Path

from orchestrator.errors import VbiError


def plot_run(run_dir: Path, variables: list[str] | None = None, out: Path | None = None) -> Path:
    """Plot ``variables`` (default: all) of ``run_dir/results.csv`` against time into a figure
    (PNG by default; the format follows the name of ``out``).

    The figure is written beside its final name and renamed: never half a figure at ``out``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    csv = Path(run_dir) / "results.csv"
    if not csv.is_file():
        raise VbiError(f"{csv}: no recorded results (run `vbi run` first)")
    try:
        data = pd.read_csv(csv)
    except (ValueError, UnicodeDecodeError) as exc:  # pandas' ParserError is a ValueError
        raise VbiError(f"{csv}: not a results table: {' '.join(str(exc).split())}") from None
    if "time" not in data.columns:
        raise VbiError(f"{csv}: not a results table: no 'time' column")
    texts = _string_variables(Path(run_dir))
    names = variables or [c for c in data.columns if c != "time" and c not in texts]
    missing = [n for n in names if n not in data.columns]
    if missing:
        raise VbiError(f"{csv}: no recorded variable {missing[0]!r}")
    asked = sorted(texts & set(names))
    if asked:
        raise VbiError(f"{csv}: {asked[0]!r} is a String variable, not plotted")
    for column in ["time", *names]:
        if not pd.api.types.is_numeric_dtype(data[column]):
            bad = data[column][pd.to_numeric(data[column], errors="coerce").isna()].iloc[0]
            raise VbiError(f"{csv}: column {column!r} holds {bad!r}, not a number")
    out = Path(out) if out else Path(run_dir) / "plot.png"
    fig, ax = plt.subplots(figsize=(8, 4.5))
    kind = out.suffix[1:].lower() or "png"
    if kind not in fig.canvas.get_supported_filetypes():
        plt.close(fig)
        raise VbiError(
            f"--out {out}: no figure format {out.suffix!r} "
            f"(one of {', '.join(sorted(fig.canvas.get_supported_filetypes()))})"
        )
    for name in names:
        ax.plot(data["time"], data[name], label=name)
    ax.set_xlabel("time (s)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    fig.tight_layout()
    partial = out.with_name(f".{out.name}.{os.getpid()}.part")
    try:
        fig.savefig(partial, dpi=120, format=kind)
        os.replace(partial, out)
    finally:
        partial.unlink(missing_ok=True)
        plt.close(fig)
    return out


def _string_variables(run_dir: Path) -> set[str]:
    """The recorded String variables of a run (its summary.json says; none if it cannot)."""
    try:
        summary = json.loads((run_dir / "summary.json").read_text())
        return {n for n, v in summary["variables"].items() if v.get("type") == "String"}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return set()
