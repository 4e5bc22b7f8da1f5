"""The grid of the service-year study: its axes, its cases and their seeds.

- ``CaseSpec``: one case of the grid (service year, traffic growth α, occupancy ρ, Monte-Carlo
  replicate ``seed``, ``path`` "fleet", "edwl" or "coupled", extra ``options``, and the study seed),
  with a stable ``case_id`` and the seeds of its random streams, pure functions of the spec;
- ``StudyGrid``: the axes (defaults: the paper's 1–20 years × α 0/3/5 % × ρ 0.07/0.15/0.30),
  and ``QUICK_GRID``, the README's main job;
- ``StudyError``: a bad study input, one line.

What a case computes is the case function's business (``orchestrator.studies.cases``); how the
grid is run, analysed and reported is ``orchestrator.studies.study``'s.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from orchestrator.errors import VbiError
from orchestrator.sweep import canonical_json, to_jsonable

COMPONENT = "study"
#: the largest seed: what an FMI Integer parameter (a Traffic FMU's seed) holds, 31 bits
MAX_SEED = 2**31 - 1
#: how traffic and bridge are coupled (orchestrator/studies/systems.py: the three wirings)
PATHS = ("fleet", "edwl", "coupled")
#: random streams of a case and the axes each is keyed by under common random numbers: the
#: same replicate sees the same road phases in every year and α (the road of year 12 is the
#: road of year 1, deteriorated), and the same traffic in every year and α at one occupancy.
STREAM_AXES = {
    "traffic": ("rho", "seed"),
    "road": ("seed",),
    "tyre": ("rho", "seed"),
    "case": ("year", "alpha", "rho", "seed", "path", "options"),
}
SEED_MASK = 0x7FFFFFFF  # seeds fit an FMI Integer (32-bit signed)


class StudyError(VbiError, ValueError):
    """A bad study input: one line naming the variable and its value."""


def canonical_number(x: float) -> float:
    """12 significant digits: 3/100 and 0.03 are one α, one case id, one seed."""
    return float(f"{float(x):.12g}")


def derive_seed(study_seed: int, stream: str, key: Mapping[str, Any]) -> int:
    """A 31-bit seed from SHA-256 of (study seed, stream, key): pure, stable across machines."""
    text = canonical_json({"study_seed": int(study_seed), "stream": stream, "key": dict(key)})
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "little") & SEED_MASK


@dataclass(frozen=True)
class CaseSpec:
    """One case of the service-year study.

    Attributes
    ----------
    year : int
        Service year t (1 = first year in service).
    alpha : float
        Traffic growth rate per year, fraction (0.03 = 3 %).
    rho : float
        Traffic occupancy of the cellular automaton, fraction of occupied cells.
    seed : int
        Monte-Carlo replicate index (0, 1, ...); the random seeds derive from it.
    path : str
        "fleet" (every vehicle in the WheelLoads FMU, fully coupled to the bridge), "edwl"
        (the same, one-way: equivalent dynamic wheel loads) or "coupled" (one FMU per vehicle).
    options : dict
        Further JSON-able options of the case function (part of the case id and its seeds).
        ``common_random_numbers`` (default True) selects the seed keys of ``STREAM_AXES``.
    study_seed : int
        The study's master seed (not in the case id: one study folder has one study seed).
    """

    year: int
    alpha: float
    rho: float
    seed: int
    path: str = "fleet"
    options: Mapping[str, Any] = field(default_factory=dict, hash=False)
    study_seed: int = 0

    def __post_init__(self) -> None:
        def bad(name: str, value: Any, why: str) -> StudyError:
            return StudyError(f"{COMPONENT}: case {name} = {value!r} {why}")

        for name in ("year", "seed", "study_seed"):
            value = getattr(self, name)
            if isinstance(value, bool) or not float(value).is_integer():
                raise bad(name, value, "must be an integer")
            object.__setattr__(self, name, int(value))
        if self.year < 1:
            raise bad("year", self.year, "must be a service year >= 1")
        for name in ("seed", "study_seed"):
            value = getattr(self, name)
            if not 0 <= value <= MAX_SEED:
                raise bad(name, value, f"must be in [0, {MAX_SEED}] (an FMI Integer, 31 bits)")
        alpha, rho = float(self.alpha), float(self.rho)
        if not (math.isfinite(alpha) and 0.0 <= alpha <= 1.0):
            raise bad("alpha", alpha, "must be a fraction in [0, 1]")
        if not (math.isfinite(rho) and 0.0 < rho < 1.0):
            raise bad("rho", rho, "must be an occupancy in (0, 1): a full road cannot move")
        object.__setattr__(self, "alpha", canonical_number(alpha))
        object.__setattr__(self, "rho", canonical_number(rho))
        if self.path not in PATHS:
            raise bad("path", self.path, f"is not one of {PATHS}")
        try:
            options = to_jsonable(dict(self.options), "options")
        except TypeError as exc:
            raise StudyError(f"{COMPONENT}: case options are not JSON data ({exc})") from exc
        object.__setattr__(self, "options", options)

    @property
    def case_id(self) -> str:
        """``y05-a3-r0.15-s002-edwl`` (+ ``-o<hash>`` of the options when there are any)."""
        text = (
            f"y{self.year:02d}-a{self.alpha * 100:.6g}-r{self.rho:.6g}-s{self.seed:03d}-{self.path}"
        )
        if self.options:
            digest = hashlib.sha256(canonical_json(self.options).encode()).hexdigest()
            text += f"-o{digest[:10]}"
        return text

    def to_dict(self) -> dict[str, Any]:
        """JSON-able description (what the case file stores)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> CaseSpec:
        """Inverse of ``to_dict``."""
        return cls(**{k: data[k] for k in cls.__dataclass_fields__ if k in data})

    def seeds(self) -> dict[str, int]:
        """Seeds of the random streams: ``traffic``, ``road``, ``tyre`` and ``case``.

        Pure functions of (study seed, case): the same in every process and on every machine,
        so serial and Dask runs are identical. With ``common_random_numbers`` (default) each
        stream is keyed only by the axes of ``STREAM_AXES``; without, every stream is keyed by
        the whole case.
        """
        crn = bool(self.options.get("common_random_numbers", True))
        full = self.to_dict()
        out = {}
        for stream, axes in STREAM_AXES.items():
            keys = axes if crn else STREAM_AXES["case"]
            out[stream] = derive_seed(self.study_seed, stream, {k: full[k] for k in keys})
        return out

    def rng(self, stream: str) -> np.random.Generator:
        """``numpy.random.default_rng`` of one stream."""
        seeds = self.seeds()
        if stream not in seeds:
            raise VbiError(f"{COMPONENT}: random stream {stream!r} is not one of {tuple(seeds)}")
        return np.random.default_rng(seeds[stream])


@dataclass
class StudyGrid:
    """The axes of a study; ``cases()`` lists them replicate-major (all of seed 0 first)."""

    years: tuple[int, ...] = tuple(range(1, 21))
    alphas: tuple[float, ...] = (0.0, 0.03, 0.05)
    rhos: tuple[float, ...] = (0.07, 0.15, 0.30)
    seeds: tuple[int, ...] = tuple(range(5))
    path: str = "fleet"
    options: dict[str, Any] = field(default_factory=dict)
    study_seed: int = 20140501

    def cases(self) -> list[CaseSpec]:
        """Every case, so that an interrupted study has whole replicates done first."""
        for name in ("years", "alphas", "rhos", "seeds"):
            if not getattr(self, name):
                raise VbiError(f"{COMPONENT}: the grid's {name} axis is empty")
        return [
            CaseSpec(y, a, r, s, self.path, self.options, self.study_seed)
            for s in self.seeds
            for r in self.rhos
            for a in self.alphas
            for y in self.years
        ]

    def as_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return to_jsonable(asdict(self))


#: the README's main job: the paper's table 5 — every service year, the three growth rates, at
#: the median occupancy, three replicates (each its own road and traffic), 40 s of traffic
QUICK_GRID = StudyGrid(
    years=tuple(range(1, 21)),
    alphas=(0.0, 0.03, 0.05),
    rhos=(0.15,),
    seeds=(0, 1, 2),
)
