"""Where the package reads its data and where it writes: its folders, named once.

- ``PACKAGE_ROOT``: the folder that holds ``orchestrator/``, ``fmus/`` (the FMU sources) and
  ``ssp/`` (parameter sets and shipped systems) side by side: a source checkout, or the
  ``site-packages`` of an installation (the three are installed as they lie in the checkout).
  Read only.
- ``CACHE``: what is built once and reused, the FMUs (``FMU_CACHE``). ``$VBI_CACHE`` if set;
  else ``build/`` of a source checkout; else ``$XDG_CACHE_HOME/vbi-cosim``
  (``~/.cache/vbi-cosim``). The compiled kernels have their own cache (fmus/common/kernel.py).
- ``results_dir()``: where runs and studies write by default, ``results/`` in the current
  folder (every command also takes ``--out``).
- ``find_system(name)``: a system file by path, or a shipped one by name (``two_mass``,
  ``verification/crawl_static``, ``ssp/examples/two_mass.ssd``).
"""

from __future__ import annotations

import os
from pathlib import Path

PACKAGE_ROOT = Path(__file__).resolve().parents[1]
FMUS_DIR = PACKAGE_ROOT / "fmus"
SSP_DIR = PACKAGE_ROOT / "ssp"
#: a source checkout has its pyproject beside the packages; an installation does not
IN_CHECKOUT = (PACKAGE_ROOT / "pyproject.toml").is_file()


def _default_cache() -> Path:
    if IN_CHECKOUT:
        return PACKAGE_ROOT / "build"
    xdg = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(xdg) / "vbi-cosim"


CACHE = Path(os.environ.get("VBI_CACHE") or _default_cache())
FMU_CACHE = CACHE / "fmus"


def results_dir() -> Path:
    """``results/`` in the current folder: the default output of runs, figures and studies."""
    return Path.cwd() / "results"


def shipped_systems() -> list[Path]:
    """The systems that come with the package (ssp/examples, ssp/verification)."""
    return sorted(SSP_DIR.glob("*/*.ssd"))


def find_system(given: str | Path) -> Path:
    """A system by path (as given, or inside the package) or a shipped system by name.

    Nothing found: the path as given (reading it then says that it is missing).
    """
    path = Path(given)
    names = (path, path.with_suffix(".ssd")) if path.name and not path.suffix else (path,)
    for candidate in (*names, *(PACKAGE_ROOT / n for n in names), *(SSP_DIR / n for n in names)):
        if candidate.exists():
            return candidate
    by_name = [p for p in shipped_systems() if p.stem == path.name]
    return by_name[0] if len(by_name) == 1 else path
