"""Property-based fuzz of the ``vbi`` command line and of SSD/SSV files (hypothesis).

An *example* is one command (``run``, ``info``, ``validate``, ``plot``, ``export-fmu``,
``build``) with random option values, on a shipped system (ssp/examples, ssp/verification)
changed by a few mutations: attribute values (numbers: NaN, negative, huge, empty; names;
units; kinds), type elements renamed (``ssc:Real`` -> ``ssc:Integer``, wrong type names),
elements removed or duplicated, a component's parameter set moved to an .ssv file and changed
there, a shipped parameter set (ssp/params) bound to a component, the file cut short or given
garbage. ``run_example`` materialises it in a fresh folder, runs it and checks the property:

- exit 0, and what the command writes is whole (a run folder: the files its manifest lists,
  rows alike in the CSV, the Parquet file and the summary; a figure; an FMU that is a zip), or
- exit 2 with exactly one ``vbi: error:`` line on stderr (``vbi validate`` may also exit 1:
  problems found, listed on stdout), and never a traceback;
- never a mixed or half-written run folder: after a failure it is as it was, or holds one
  whole failed run; no staging folder, no temporary or partial file is left anywhere;
- bounded time: in-process examples are timed, subprocess ones killed after ``TIMEOUT``.

Used by tests/robustness/test_fuzz_cli.py (a fixed, bounded set of examples) and
scripts/fuzz_cli.py (as many as asked, with a tally of the outcomes). ``quick=True`` leaves out
what is slow (rebuilding every FMU, validating heavy systems).
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import os
import random
import re
import shutil
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

from hypothesis import strategies as st

from orchestrator.paths import FMU_CACHE as DEFAULT_OUT
from orchestrator.paths import PACKAGE_ROOT as REPO_ROOT

SYSTEMS = {
    "two_mass": REPO_ROOT / "ssp" / "examples" / "two_mass.ssd",
    "faulty": REPO_ROOT / "ssp" / "examples" / "faulty.ssd",
    "yang_yau": REPO_ROOT / "ssp" / "verification" / "sprung_mass_yang_yau.ssd",
    "fryba": REPO_ROOT / "ssp" / "verification" / "fryba_moving_force.ssd",
    "crawl": REPO_ROOT / "ssp" / "verification" / "crawl_static.ssd",
}
LIGHT = ("two_mass", "faulty")  # systems whose FMUs validate and export in about a second
PARAMS = sorted((REPO_ROOT / "ssp" / "params").glob("*.ssv"))
NS_SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
NS_SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
TIMEOUT = 120.0  # s, for a subprocess example
SLOW = 60.0  # s, an in-process example taking longer is reported

NUMBERS = ["", "NaN", "nan", "-1", "0", "-0", "1", "2.5", "1e308", "-1e308", "1e400", "inf",
           "-INF", "abc", "true", "false", " 1 ", "0x10", "1e-300", "1" + "0" * 20]  # fmt: skip
TYPES = ["Real", "Integer", "Boolean", "String", "Enumeration", "Binary", "Float64", "real", ""]
UNITS = ["m", "mm", "N", "kN", "m/s", "m/s2", "1", "", "bogus", "s"]
KINDS = ["input", "output", "parameter", "calculatedParameter", "inout", "local", ""]
ROLES = ["vehicle", "road", "bridge", "traffic"]


# ------------------------------------------------------------------------------ the catalogue
@dataclass(frozen=True)
class Base:
    """What the strategies need to know of one shipped system."""

    name: str
    path: Path
    n_elements: int  # of the parsed SSD, root included, in document order
    with_attributes: tuple[tuple[int, tuple[str, ...]], ...]  # (element, its attribute names)
    type_elements: tuple[int, ...]  # ssc:Real, ssv:Integer, ... elements
    components: tuple[str, ...]
    variables: dict[str, tuple[str, ...]]  # component -> its FMU's variable names
    names: tuple[str, ...]  # every name in the SSD: components, connectors, parameters


@cache
def base(name: str) -> Base:
    path = SYSTEMS[name]
    root = ET.parse(path).getroot()
    elements = list(root.iter())
    with_attributes, types, names = [], [], set()
    for i, e in enumerate(elements):
        if e.attrib:
            with_attributes.append((i, tuple(sorted(e.attrib))))
        if _local(e.tag) in ("Real", "Integer", "Boolean", "String", "Enumeration"):
            types.append(i)
        for key in ("name", "startConnector", "endConnector", "startElement", "endElement"):
            if e.get(key):
                names.add(e.get(key))
    components = tuple(c.get("name") for c in root.iter(f"{{{NS_SSD}}}Component") if c.get("name"))
    return Base(name, path, len(elements), tuple(with_attributes), tuple(types), components,
                _variables(name), tuple(sorted(names)))  # fmt: skip


def _variables(name: str) -> dict[str, tuple[str, ...]]:
    from orchestrator.compose import ensure_fmus
    from orchestrator.fmu import FmuDescription
    from orchestrator.ssp import read_system

    system = read_system(SYSTEMS[name])
    ensure_fmus(system)
    return {n: tuple(FmuDescription(c.source_path).variables) for n, c in system.components.items()}


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


# ------------------------------------------------------------------------------ examples
@dataclass(frozen=True)
class Mutation:
    """One change of the SSD: ``kind`` and its arguments (indices into the parsed base)."""

    kind: str  # set | retag | remove | duplicate | externalize | bind | truncate | garbage
    args: tuple

    def __str__(self) -> str:
        return f"{self.kind}{self.args!r}"


@dataclass(frozen=True)
class Example:
    """A command line (placeholders ``{system}``, ``{out}``, ``{run}``, ``{fmu}``) on a
    mutated system, in-process or in a subprocess."""

    command: str
    system: str
    mutations: tuple[Mutation, ...]
    argv: tuple[str, ...]
    out: str  # what ``{out}`` is: fresh | run | file | under-file | read-only | empty
    results: tuple[str, ...] = ()  # damage done to the run folder's files (plot)
    subprocess: bool = False

    def __str__(self) -> str:
        muts = "; ".join(map(str, self.mutations)) or "none"
        return (f"vbi {' '.join(self.argv)}  [system {self.system}, mutations: {muts}, "
                f"out: {self.out}, results: {list(self.results)}]")  # fmt: skip


def _value(b: Base) -> st.SearchStrategy[str]:
    return st.one_of(
        st.sampled_from(NUMBERS),
        st.floats(allow_nan=True, allow_infinity=True).map(repr),
        st.integers(-(2**40), 2**40).map(str),
        st.sampled_from(b.names + b.components),
        st.sampled_from(TYPES + UNITS + KINDS),
        st.text(XML_CHARACTERS, max_size=10),
        st.sampled_from(
            [str(p) for p in sorted(DEFAULT_OUT.glob("*.fmu"))[:4]]
            + ["nope.fmu", "http://example.com/x.fmu", ".", "../x.fmu"]
        ),  # fmt: skip
    )


MUTATIONS = ["set"] * 5 + ["retag"] * 2 + ["remove"] * 2 + ["duplicate", "externalize",
             "bind", "truncate", "garbage"]  # fmt: skip


@st.composite
def mutation(draw: Any, b: Base, rnd: random.Random) -> Mutation:
    kind = _pick(rnd, MUTATIONS)
    if kind == "set":
        index, attrs = draw(st.sampled_from(b.with_attributes))
        attr = draw(st.sampled_from(attrs + ("name", "unit", "value")))
        return Mutation(kind, (index, attr, draw(_value(b))))
    if kind == "retag":
        index = draw(st.sampled_from(b.type_elements))
        return Mutation(kind, (index, draw(st.sampled_from(TYPES))))
    if kind in ("remove", "duplicate"):
        return Mutation(kind, (draw(st.integers(1, b.n_elements - 1)),))
    if kind == "externalize":
        edit = st.tuples(st.integers(0, 40), st.sampled_from(TYPES), _value(b))
        edits = tuple(draw(st.lists(edit, max_size=2)))
        return Mutation(kind, (draw(st.sampled_from(b.components)), edits))
    if kind == "bind":
        shipped = draw(st.sampled_from(PARAMS)).name
        return Mutation(kind, (draw(st.sampled_from(b.components)), shipped))
    if kind == "truncate":
        return Mutation(kind, (draw(st.floats(0.0, 1.0)),))
    return Mutation(kind, (draw(st.floats(0.0, 1.0)), draw(st.text(min_size=1, max_size=8))))


#: characters an XML attribute can hold (others make every file malformed, a dull example)
XML_CHARACTERS = st.characters(exclude_categories=("Cs", "Cc"))


def _pick(rnd: random.Random, items: list | tuple) -> Any:
    """One of ``items``, each as likely (hypothesis' own choices lean to the first ones, and
    to zero: the frequencies that make an example interesting come from ``rnd``)."""
    return rnd.choice(list(items))


def _chance(rnd: random.Random, percent: int) -> bool:
    """True in ``percent`` % of the draws."""
    return rnd.random() * 100 < percent


def _opt(draw: Any, rnd: random.Random, name: str, values: st.SearchStrategy,
         percent: int = 50) -> list[str]:  # fmt: skip
    """``[name=value]`` in ``percent`` % of the draws, else []."""
    return [f"{name}={draw(values)}"] if _chance(rnd, percent) else []


def _mostly(draw: Any, rnd: random.Random, good: st.SearchStrategy, bad: st.SearchStrategy,
            percent: int) -> str:  # fmt: skip
    """A value of ``bad`` in ``percent`` % of the draws, else of ``good``."""
    return draw(bad if _chance(rnd, percent) else good)


# the run's times keep every example short: at most a few hundred steps
STOPS = st.sampled_from(["0.001", "0.005", "0.01", "0.02"])
STEPS = st.sampled_from(["1e-4", "5e-4", "1e-3", "0.002", "0.01"])
STARTS = st.sampled_from(["0", "0.001", "-0.005", "nan", "inf", "1", "x"])
INTERVALS = st.sampled_from(["0.001", "0.005", "1e-9", "1e9"])
BAD_TIMES = st.sampled_from(["0", "-1", "nan", "inf", "x", ""])
PATTERNS = ["*", "{c}.*", "{c}.{v}", "", "[", "bogus.*", "*.x?"]
SETS = ["--set={}.{}={}", "--set={}{}{}", "--set={}.{}"]
ALGORITHMS = st.sampled_from(["gauss-seidel", "jacobi"])
EXTRAPOLATIONS = st.sampled_from(["none", "linear"])
ITERATIONS = st.sampled_from(["0", "1", "2"])


def _either(good: st.SearchStrategy, bad: st.SearchStrategy, valid: bool) -> st.SearchStrategy:
    return good if valid else st.one_of(good, bad)


@st.composite
def run_options(draw: Any, b: Base, rnd: random.Random, valid: bool) -> list[str]:
    """Options of ``vbi run``; with ``valid``, only values it should accept."""
    bad = 0 if valid else 10
    argv = [f"--stop={_mostly(draw, rnd, STOPS, BAD_TIMES, bad)}"]
    argv.append(f"--step={_mostly(draw, rnd, STEPS, BAD_TIMES, bad)}")
    argv += _opt(draw, rnd, "--start", STARTS, bad)
    argv += _opt(draw, rnd, "--output-interval", _either(INTERVALS, BAD_TIMES, valid), 25)
    argv += _opt(draw, rnd, "--algorithm", _either(ALGORITHMS, st.just("newton"), valid), 25)
    argv += _opt(draw, rnd, "--extrapolation", _either(EXTRAPOLATIONS, st.just("cubic"), valid),
                 20)  # fmt: skip
    argv += _opt(draw, rnd, "--iterations", _either(ITERATIONS, st.sampled_from(["-1", "x"]),
                                                    valid), 20)  # fmt: skip
    if _chance(rnd, 15):
        order = draw(st.permutations(b.components))
        if not valid:
            order = order[: draw(st.integers(0, len(order)))] + _pick(rnd, [[], ["ghost"]])
        argv.append(f"--order={','.join(order)}")
    if valid:
        for _ in range(_pick(rnd, [0, 1])):
            c = _pick(rnd, b.components)
            argv.append("--record=" + _pick(rnd, ["*", f"{c}.*"]))
        return argv + ["--no-progress"] * _chance(rnd, 90)
    comp = st.sampled_from(b.components + ("ghost",))
    for _ in range(_pick(rnd, [0, 0, 0, 1, 1, 2])):
        c = draw(comp)
        var = draw(st.sampled_from(b.variables.get(c, ("x",)) + ("nonesuch",)))
        form = SETS[0] if _chance(rnd, 85) else draw(st.sampled_from(SETS[1:]))
        argv.append(form.replace("{}", c, 1).replace("{}", var, 1).replace("{}", draw(_value(b))))
    for _ in range(_pick(rnd, [0, 0, 1, 2])):
        c = draw(comp)
        var = draw(st.sampled_from(b.variables.get(c, ("x",))))
        pattern = draw(st.sampled_from(PATTERNS))
        argv.append("--record=" + pattern.replace("{c}", c).replace("{v}", var))
    if _chance(rnd, 90):
        argv.append("--no-progress")
    return argv


COMMANDS = ["run"] * 12 + ["info", "validate", "plot"] * 2 + ["export-fmu", "build"]
OUTS = ["fresh"] * 6 + ["run"] * 3 + ["file", "under-file", "read-only", "empty"]
DAMAGE = ["truncate", "garbage", "no-time", "text-cell", "empty", "delete", "summary"]
FIGURES = ["{out}/plot.png", "{out}/p.svg", "{out}/p.foo", "{out}"]
EXPORTS = ["{out}/s.fmu", "{out}/s.zip"]


@st.composite
def examples(draw: Any, quick: bool = True, in_subprocess: bool | None = None) -> Example:
    """One example; ``quick`` leaves out the slow commands, ``in_subprocess`` forces where
    it runs (None: in-process, now and then a subprocess)."""
    rnd = draw(st.randoms(use_true_random=True))
    command = _pick(rnd, COMMANDS)
    light = command in ("validate", "export-fmu") and quick
    system = _pick(rnd, LIGHT if light else tuple(SYSTEMS))
    b = base(system)
    valid = _chance(rnd, 40)  # an example the command should carry out: no mutation
    n_mutations = 0 if valid else _pick(rnd, [1, 1, 2, 3])
    mutations = tuple(draw(mutation(b, rnd)) for _ in range(n_mutations))
    out = _pick(rnd, ["fresh", "fresh", "run", "empty"] if valid else OUTS)
    results: tuple[str, ...] = ()
    if command == "run":
        argv = ["run", "{system}", *draw(run_options(b, rnd, valid)), "--out={out}"]
    elif command == "info":
        argv = ["info", "{system}"] + draw(st.sampled_from([[], ["--variables"]]))
    elif command == "validate":
        target = draw(st.sampled_from(["{system}", "{system}", "{fmu}"]))
        argv = ["validate", target] + _opt(draw, rnd, "--role", st.sampled_from(ROLES + ["boat"]))
    elif command == "plot":
        mutations = ()
        results = () if valid else tuple(draw(st.lists(st.sampled_from(DAMAGE), max_size=2)))
        argv = ["plot", "{run}"]
        if draw(st.booleans()):
            argv.append("--variables")
            argv += draw(st.lists(st.sampled_from(["mass1.x", "mass2.v", "time", "ghost", ""]),
                                  max_size=2))  # fmt: skip
        argv += _opt(draw, rnd, "--out", st.sampled_from(FIGURES))
    elif command == "export-fmu":
        argv = ["export-fmu", "{system}", "--out=" + draw(st.sampled_from(EXPORTS))]
        argv += _opt(draw, rnd, "--step", st.sampled_from(["0.001", "0", "-1", "nan", "inf", "x"]))
    else:
        mutations = ()
        outs = [[], ["--out={out}/x"]] + ([] if quick else [["--out={out}/fmus"]])
        argv = ["build"] + draw(st.sampled_from(outs))
        if argv[1:] == ["--out={out}/fmus"] and _chance(rnd, 50):
            argv.append("--force")  # into a new folder only: build/fmus is what the rest uses
        if not quick and _chance(rnd, 20):
            argv.append("--validate")
        if quick and out in ("fresh", "run", "empty"):
            out = "file"  # a build into a fresh folder is the slow full build
    if in_subprocess is None:
        in_subprocess = _chance(rnd, 5)
    return Example(command, system, mutations, tuple(argv), out, results, in_subprocess)


# ------------------------------------------------------------------------------ materialise
def _apply(b: Base, mutations: tuple[Mutation, ...], folder: Path) -> Path:
    """Write the mutated SSD (and any .ssv it binds) into ``folder``; return the SSD."""
    root = ET.parse(b.path).getroot()
    for e in root.iter(f"{{{NS_SSD}}}Component"):  # sources become absolute: we moved
        source = e.get("source", "")
        if source.startswith("../../build/fmus/"):
            e.set("source", str(DEFAULT_OUT / source.rsplit("/", 1)[-1]))
    variants = b.path.parent / "fmu_variants.json"
    if variants.is_file():
        shutil.copy(variants, folder / variants.name)
    texts: list[tuple[float, str | None]] = []
    for m in mutations:
        elements = list(root.iter())
        if m.kind in ("set", "retag", "remove", "duplicate"):
            index = m.args[0]
            if index >= len(elements) or (m.kind in ("remove", "duplicate") and index == 0):
                continue  # an earlier mutation removed it
            e = elements[index]
            if m.kind == "set":
                e.set(m.args[1], m.args[2])
            elif m.kind == "retag":
                ns = e.tag[: e.tag.index("}") + 1] if e.tag.startswith("{") else ""
                e.tag = ns + m.args[1] if m.args[1] else ns + "Unknown"
            else:
                parent = next((p for p in elements if e in list(p)), None)
                if parent is not None:
                    if m.kind == "remove":
                        parent.remove(e)
                    else:
                        parent.insert(list(parent).index(e) + 1, copy.deepcopy(e))
        elif m.kind in ("externalize", "bind"):
            comp = next((c for c in root.iter(f"{{{NS_SSD}}}Component")
                         if c.get("name") == m.args[0]), None)  # fmt: skip
            if comp is None:
                continue
            if m.kind == "bind":
                bindings = comp.find(f"{{{NS_SSD}}}ParameterBindings")
                if bindings is None:
                    bindings = ET.SubElement(comp, f"{{{NS_SSD}}}ParameterBindings")
                shutil.copy(REPO_ROOT / "ssp" / "params" / m.args[1], folder / m.args[1])
                ET.SubElement(bindings, f"{{{NS_SSD}}}ParameterBinding", source=m.args[1])
            else:
                _externalize(comp, m.args[0], m.args[1], folder)
        else:
            texts.append((m.args[0], None if m.kind == "truncate" else m.args[1]))
    data = ET.tostring(root, encoding="unicode")
    for where, garbage in texts:
        cut = int(where * len(data))
        data = data[:cut] if garbage is None else data[:cut] + garbage + data[cut:]
    path = folder / b.path.name
    path.write_text(data, encoding="utf-8", errors="surrogateescape")
    return path


def _externalize(comp: ET.Element, name: str, edits: tuple, folder: Path) -> None:
    """Move the component's inline parameter set into ``<name>.ssv`` and edit it there."""
    pset = comp.find(f".//{{{NS_SSV}}}ParameterSet")
    binding = comp.find(f".//{{{NS_SSD}}}ParameterBinding")
    if pset is None or binding is None:
        return
    params = list(pset.iter(f"{{{NS_SSV}}}Parameter"))
    for index, vtype, value in edits:
        if params:
            p = params[index % len(params)]
            for child in list(p):
                child.tag = f"{{{NS_SSV}}}{vtype or 'Unknown'}"
                child.set("value", value)
    file = folder / f"{name}.ssv"
    file.write_text(ET.tostring(pset, encoding="unicode"), encoding="utf-8",
                    errors="surrogateescape")  # fmt: skip
    for child in list(binding):
        binding.remove(child)
    binding.set("source", file.name)


@cache
def finished_run(folder: Path) -> Path:
    """A run of two_mass (5 steps), written once per ``folder``, for plot and --out."""
    from orchestrator.cli import main

    out = folder / "two_mass-run"
    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
        code = main(["run", str(SYSTEMS["two_mass"]), "--stop", "0.005", "--no-progress",
                     "--out", str(out)])  # fmt: skip
    assert code == 0, "the two_mass run the fuzz starts from failed"
    return out


def _damage(run: Path, damage: tuple[str, ...]) -> None:
    """Spoil the run folder's files as ``damage`` says (for ``vbi plot``)."""
    csv, summary = run / "results.csv", run / "summary.json"
    for d in damage:
        data = csv.read_bytes() if csv.exists() else None
        if data is None and d != "summary":
            continue
        if d == "truncate":
            csv.write_bytes(data[: len(data) // 2])
        elif d == "garbage":
            csv.write_bytes(data + b'\n"unclosed,\xff\n')
        elif d == "no-time":
            csv.write_bytes(data.replace(b"time", b"t", 1))
        elif d == "text-cell":
            head, _, last = data.rstrip(b"\n").rpartition(b"\n")
            csv.write_bytes(head + b"\n" + b"x," + last.split(b",", 1)[-1] + b"\n")
        elif d == "empty":
            csv.write_bytes(b"")
        elif d == "delete":
            csv.unlink()
        elif d == "summary":
            summary.write_text("{")


@dataclass
class Outcome:
    """What an example did, and what in it breaks the property."""

    code: int | None
    stdout: str
    stderr: str
    seconds: float
    violations: list[str] = field(default_factory=list)

    @property
    def kind(self) -> str:
        """The outcome in a few words, numbers and paths left out (for the tally)."""
        if self.violations:
            return "VIOLATION"
        lines = [line for line in self.stderr.splitlines() if line.startswith("vbi: error: ")]
        if not lines:
            return f"exit {self.code}"
        text = re.sub(r"(/|\w+://)[^\s:;,)']*", "<path>", lines[0][len("vbi: error: ") :])
        text = re.sub(r"'[^']*'|\"[^\"]*\"|[-+]?\d[\w.+-]*", "_", text)
        return f"exit {self.code}: " + " ".join(text.split()[:7])


def run_example(example: Example, workdir: Path, read_only: Path | None) -> Outcome:
    """Materialise ``example`` in the empty folder ``workdir``, run it, check the property.

    ``read_only`` is a folder no one can write into (or None: ``read-only`` becomes ``file``).
    """
    b = base(example.system)
    system = _apply(b, example.mutations, workdir)
    shared = workdir.parent / "shared"
    shared.mkdir(exist_ok=True)
    run = workdir / "run"
    shutil.copytree(finished_run(shared), run)
    _damage(run, example.results)
    out = _out(example.out, workdir, read_only)
    fmu = str(DEFAULT_OUT / "Oscillator.fmu")
    places = {"{system}": system, "{out}": out, "{run}": run, "{fmu}": fmu}
    argv = [_placed(a, places) for a in example.argv]
    target = _target(example, argv, out)
    before = _snapshot(target) if target is not None else None
    started = time.perf_counter()
    code, stdout, stderr = (_subprocess if example.subprocess else _in_process)(argv)
    outcome = Outcome(code, stdout, stderr, time.perf_counter() - started)
    outcome.violations = _violations(example, outcome, target, before, workdir, out)
    return outcome


def _placed(arg: str, places: dict[str, Any]) -> str:
    for key, value in places.items():
        arg = arg.replace(key, str(value))
    return arg


def _out(kind: str, workdir: Path, read_only: Path | None) -> Path:
    if kind == "read-only" and read_only is None:
        kind = "file"
    if kind == "fresh":
        return workdir / "out"
    if kind == "run":
        return workdir / "run"
    if kind == "empty":
        (workdir / "out").mkdir()
        return workdir / "out"
    if kind == "read-only":
        return read_only / "out"
    (workdir / "a-file").write_text("not a folder")
    return workdir / "a-file" if kind == "file" else workdir / "a-file" / "out"


def _target(example: Example, argv: list[str], out: Path) -> Path | None:
    """The run folder a ``run`` writes into (None for other commands)."""
    return out if example.command == "run" else None


def _snapshot(folder: Path) -> dict[str, bytes] | None:
    if not folder.is_dir():
        return None
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def _in_process(argv: list[str]) -> tuple[int | None, str, str]:
    from orchestrator.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 2
        except KeyboardInterrupt:
            raise
        except BaseException:  # noqa: BLE001 - the property: nothing may escape main
            import traceback

            err.write(traceback.format_exc())
            code = None
    return code, out.getvalue(), err.getvalue()


def _subprocess(argv: list[str]) -> tuple[int | None, str, str]:
    cmd = [sys.executable, "-m", "orchestrator.cli", *argv]
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO_ROOT,
                              timeout=TIMEOUT, errors="replace")  # fmt: skip
    except subprocess.TimeoutExpired as exc:
        return None, "", f"TIMEOUT after {TIMEOUT} s\n{exc.stderr or ''}"
    return done.returncode, done.stdout, done.stderr


def _violations(example: Example, outcome: Outcome, target: Path | None,
                before: dict | None, workdir: Path, out: Path) -> list[str]:  # fmt: skip
    found = []
    err = outcome.stderr
    errors = [line for line in err.splitlines() if line.startswith("vbi: error: ")]
    allowed = (0, 2, 1) if example.command == "validate" else (0, 2)
    if "Traceback" in err:
        found.append("a traceback on stderr")
    if outcome.code not in allowed:
        found.append(f"exit code {outcome.code}")
    if outcome.code == 2 and len(errors) != 1:
        found.append(f"{len(errors)} 'vbi: error:' lines with exit 2")
    if outcome.code in (0, 1) and errors:
        found.append(f"a 'vbi: error:' line with exit {outcome.code}")
    if outcome.code == 1 and "problem(s)" not in outcome.stdout:
        found.append("exit 1 without a list of problems")
    if not example.subprocess and outcome.seconds > SLOW:
        found.append(f"took {outcome.seconds:.0f} s")
    for p in workdir.rglob("*"):
        if p.name.startswith(".vbi-run-") or p.name.endswith((".tmp", ".part")):
            found.append(f"left {p.relative_to(workdir)}")
    if target is not None:
        found += _run_folder_problems(target, before, outcome.code)
    if outcome.code == 0 and example.command == "export-fmu":
        fmu = Path(next(a.split("=", 1)[1] for a in _expanded(example, out) if "--out" in a))
        if not (
            zipfile.is_zipfile(fmu) and "modelDescription.xml" in zipfile.ZipFile(fmu).namelist()
        ):
            found.append(f"exit 0 but {fmu} is not an FMU")
    if outcome.code == 0 and example.command == "plot":
        figure = outcome.stdout.strip().rsplit("figure: ", 1)[-1]
        if not (Path(figure).is_file() and Path(figure).stat().st_size > 0):
            found.append(f"exit 0 but no figure at {figure}")
    return found


def _names(archive: Path) -> list[str]:
    with zipfile.ZipFile(archive) as zf:
        return zf.namelist()


def _expanded(example: Example, out: Path) -> list[str]:
    return [_placed(a, {"{out}": out}) for a in example.argv]


def _run_folder_problems(folder: Path, before: dict | None, code: int | None) -> list[str]:
    if code == 0:
        return _whole_run(folder, "ok")
    now = _snapshot(folder)
    if now == before or not now:
        return []
    return _whole_run(folder, "failed")


def _whole_run(folder: Path, status: str) -> list[str]:
    """Problems of a run folder that should hold one whole run with ``status``."""
    import pyarrow.parquet as pq

    try:
        manifest = json.loads((folder / "manifest.json").read_text())
    except (OSError, ValueError) as exc:
        return [f"{folder}: no readable manifest ({exc})"]
    problems = []
    if manifest.get("status") != status:
        problems.append(f"{folder}: manifest status {manifest.get('status')!r}, not {status!r}")
    listed = set(manifest.get("files", {}))
    present = {p.name for p in folder.iterdir()} - {"manifest.json"}
    if listed != present:
        problems.append(
            f"{folder}: files {sorted(present)} but the manifest lists {sorted(listed)}"
        )
    for name, size in manifest.get("files", {}).items():
        if (folder / name).is_file() and (folder / name).stat().st_size != size:
            problems.append(f"{folder}/{name}: {size} bytes listed, another size found")
    if "results.csv" in present:
        try:
            rows = len((folder / "results.csv").read_text().splitlines()) - 1
            samples = json.loads((folder / "summary.json").read_text())["samples"]
            parquet = pq.read_table(folder / "results.parquet").num_rows if rows else 0
        except (OSError, ValueError, KeyError) as exc:
            return problems + [f"{folder}: unreadable results ({exc})"]
        if not rows == samples == parquet:
            problems.append(f"{folder}: {rows} CSV rows, {samples} samples, {parquet} Parquet")
    return problems


# ------------------------------------------------------------------------------ read-only
@contextlib.contextmanager
def read_only_folder(parent: Path):
    """A folder no one can write into (mode 555; for root also the immutable flag), or None."""
    folder = parent / "read-only"
    folder.mkdir()
    folder.chmod(0o555)
    immutable = False
    if os.geteuid() == 0:
        immutable = (
            subprocess.run(["chattr", "+i", str(folder)], capture_output=True).returncode == 0
        )
    try:
        try:
            (folder / "probe").touch()
        except OSError:
            yield folder
        else:
            yield None
    finally:
        if immutable:
            subprocess.run(["chattr", "-i", str(folder)], capture_output=True)
        folder.chmod(0o755)
