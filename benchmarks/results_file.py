"""How every benchmark script ends: its table printed and written to benchmarks/results/."""

from __future__ import annotations

from pathlib import Path


def publish(lines: list[str], out: Path) -> str:
    """Print ``lines`` and write them to ``out`` (folders created); return the text."""
    text = "\n".join(lines) + "\n"
    print(text, end="")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    return text
