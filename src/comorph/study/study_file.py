"""A study file, validated with pydantic, and the cases it makes.

    name: manipulator_payloads              # optional; default: the file's name without .yaml
    spec: spec.yaml                         # the base spec, relative to this file
    vary:                                   # dotted paths into the base spec's YAML mapping
      grid:                                 # every combination of these
        payloads.object.mass: [1, 2, 3]     # a list of values ...
        task.duration: {start: 1.5, stop: 2.5, num: 3}   # ... or a range (both ends included)
      zip:                                  # these together: value k of each in case k
        parameters.link1_length.value: [0.20, 0.25]
        parameters.link2_length.value: [0.30, 0.35]
      latin_hypercube: {samples: 8, seed: 1, ranges: {payloads.object.mass: {start: 1, stop: 8}}}
    run: {iterations: 100, mode: force, strategy: minimax, verify: true, report: true}
    pareto: [peak, mass]                    # the objectives the front is over (all minimised)

The blocks given combine as a product: every grid axis, the zipped values as one axis, the Latin
hypercube's samples as one axis. A path's parts are a mapping's keys, a list's indices, or the
`name` of a list's item (`payloads.object.mass`), and the whole path must exist in the base spec.

What is wrong with the study itself (its shape, a path the base spec does not have, zipped lists
of different lengths, a base spec that is not valid) refuses the study with a one-line error before
any case runs. A case whose spec the spec's own checks refuse (a mass of -1, a length outside its
bounds) is kept, with that one-line error, and recorded `failed` without running: the other cases run.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from comorph.errors import ComorphError, SpecError, shown
from comorph.record.run_directory import safe_run_name
from comorph.record.run_record import portable_spec_dict
from comorph.solve.options import EditMode, ForceStrategy, OptimizeOptions
from comorph.spec import parse_spec, read_yaml

# The objectives a Pareto front can be over: the peak actuator force, the RMS actuator force, the
# positive mechanical work and the total mass (each run's result.json), and the replayed peak.
Objective = Literal["peak", "rms", "work", "mass", "replay_peak"]
OBJECTIVES = Objective.__args__
MAX_CASES = 100_000  # a product that large is a mistake in the study, not a study


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class ValueRange(_Strict):
    """`num` evenly spaced values from `start` to `stop`, both included."""

    start: float
    stop: float
    num: int = Field(ge=1)

    def values(self) -> list[float]:
        return [float(v) for v in np.linspace(self.start, self.stop, self.num)]


class Interval(_Strict):
    start: float
    stop: float


class LatinHypercube(_Strict):
    """`samples` points over the ranges, one in each of `samples` equal slices of every range."""

    samples: int = Field(ge=1)
    seed: int = 0
    ranges: dict[str, Interval] = Field(min_length=1)

    def points(self) -> list[dict[str, float]]:
        rng = np.random.default_rng(self.seed)
        n, paths = self.samples, list(self.ranges)
        slices = np.stack([rng.permutation(n) for _ in paths], axis=1)  # sample k falls in slice slices[k, j] of range j
        unit = (slices + rng.random((n, len(paths)))) / n
        return [{path: float(self.ranges[path].start + u * (self.ranges[path].stop - self.ranges[path].start)) for path, u in zip(paths, row)} for row in unit]


Values = list[Any] | ValueRange


class Vary(_Strict):
    grid: dict[str, Values] = {}
    zip: dict[str, Values] = {}
    latin_hypercube: LatinHypercube | None = None


class RunOptions(_Strict):
    """How every case runs: `comorph optimize`'s options (defaults as there, but 100 iterations)."""

    iterations: int = Field(100, ge=1)
    mode: EditMode = EditMode.FORCE
    parameter: str | None = None  # mode param: the design parameter edited
    delta: float | None = None  # mode param: its change per iteration (SI units)
    rate: float = Field(0.01, gt=0.0, lt=1.0)
    strategy: ForceStrategy = ForceStrategy.MINIMAX
    verify: bool = True  # the verification (dense dynamics, limits between frames, MuJoCo replay)
    report: bool = True  # each case's report.html

    @model_validator(mode="after")
    def _edit_needs_parameter(self) -> RunOptions:
        edits = self.parameter is not None or self.delta is not None
        if self.mode is EditMode.PARAMETER and (self.parameter is None or self.delta is None):
            raise ValueError("mode param needs parameter and delta (e.g. parameter: link1_length, delta: 0.001)")
        if edits and self.mode is not EditMode.PARAMETER:
            raise ValueError(f"parameter and delta are for mode param, not mode {self.mode.value}; give mode: param or drop them")
        return self

    def optimize_options(self) -> OptimizeOptions:
        return OptimizeOptions(mode=self.mode, iterations=self.iterations, parameter=self.parameter, delta=self.delta, rate=self.rate, strategy=self.strategy)


class StudyFile(_Strict):
    name: str | None = None
    spec: str
    vary: Vary
    run: RunOptions = RunOptions()
    pareto: list[Objective] = Field(["peak", "mass"], min_length=1)

    @field_validator("pareto")
    @classmethod
    def _objectives_once(cls, pareto: list[str]) -> list[str]:
        if len(set(pareto)) < len(pareto):
            raise ValueError(f"{pareto} names an objective twice; name each once")
        return pareto


@dataclass(frozen=True)
class Case:
    """One case of a study: the base spec with its inputs put in."""

    index: int
    name: str  # its run directory's name under the study's folder
    inputs: dict[str, Any]  # dotted path -> value
    spec_data: dict  # the case's spec: with every default filled in when it is valid, else as written
    error: str  # "" or the one-line error the spec's checks gave
    hash: str  # of the case's spec and the run options: what identifies a finished case


@dataclass(frozen=True)
class Study:
    path: Path  # the study file
    name: str
    spec_path: Path  # the base spec
    file: StudyFile
    cases: list[Case]

    @property
    def paths(self) -> list[str]:
        """The varied paths, in the order the study names them."""
        return list(self.cases[0].inputs) if self.cases else []

    @property
    def default_out(self) -> Path:
        return Path("runs") / safe_run_name(self.name)


def load_study(path: str | Path, iterations: int | None = None) -> Study:
    """Read and check a study file and make its cases (the checks are in the module docstring).
    `iterations` replaces the study's own `run.iterations` (the command line's --iterations)."""
    path = Path(path)
    if not path.is_file():
        raise SpecError(str(path), "no such study file", "give the path of a study YAML file")
    data = read_yaml(path, str(path))
    if not isinstance(data, dict):
        raise SpecError(str(path), "is not a mapping of fields", "write the study as YAML key: value pairs (spec, vary, run, pareto)")
    if iterations is not None:
        if iterations < 1:
            raise SpecError("--iterations", f"must be at least 1 (got {iterations})", "give e.g. --iterations 100")
        data = {**data, "run": {**(data.get("run") or {}), "iterations": iterations}}
    try:
        study = StudyFile.model_validate(data)
    except ValidationError as error:
        raise _study_error(error) from None
    spec_path = (path.parent / study.spec).resolve()
    if not spec_path.is_file():
        raise SpecError("spec", f"no such spec file '{shown(study.spec)}'", "give the base spec's path relative to the study file")
    base = read_yaml(spec_path, "spec")
    try:
        parse_spec(copy.deepcopy(base), source=str(spec_path), directory=spec_path.parent)
    except SpecError as error:
        raise SpecError("spec", f"the base spec {shown(study.spec)} is not valid ({error})", "fix that file first") from None
    if study.run.parameter is not None and study.run.parameter not in (base.get("parameters") or {}):
        raise SpecError("run.parameter", f"'{shown(study.run.parameter)}' is not a design parameter of the base spec", f"use one of {sorted(base.get('parameters') or {})}")
    name = study.name or path.stem
    cases = make_cases(study, base, spec_path.parent)
    return Study(path.resolve(), name, spec_path, study, cases)


def make_cases(study: StudyFile, base: dict, spec_directory: Path) -> list[Case]:
    axes = _axes(study.vary)
    for field, path in _fields(study.vary):
        _locate(base, path, field)  # refuse a path the base spec does not have, before any case is made
    count = math.prod(len(axis) for axis in axes)
    if count > MAX_CASES:
        raise SpecError("vary", f"makes {count} cases, more than {MAX_CASES}", "vary fewer values, or split the study")
    options = study.run.model_dump(mode="json")
    width = max(3, len(str(count)))
    cases = []
    for index, combination in enumerate(itertools.product(*axes), start=1):
        inputs = {path: value for part in combination for path, value in part.items()}
        data = copy.deepcopy(base)
        for path, value in inputs.items():
            container, key = _locate(data, path, path)
            container[key] = copy.deepcopy(value)
        name = safe_run_name(f"case-{index:0{width}d}-" + "-".join(f"{path}={_short(value)}" for path, value in inputs.items()))
        try:
            spec_data, error = portable_spec_dict(parse_spec(copy.deepcopy(data), source=name, directory=spec_directory)), ""
        except ComorphError as refused:  # the case's own error, saying which of the study's values led to it
            spec_data, error = data, f"{', '.join(f'{path} = {shown(value)}' for path, value in inputs.items())}: {refused}"
        cases.append(Case(index, name, inputs, spec_data, error, case_hash(spec_data, options)))
    return cases


def case_hash(spec_data: dict, options: dict) -> str:
    """The identity of a case: its canonical spec and the options it runs with."""
    text = json.dumps({"spec": spec_data, "run": options}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _axes(vary: Vary) -> list[list[dict[str, Any]]]:
    """One list per axis of the product; each item the values one case takes from that axis."""
    axes = [[{path: value} for value in _values(values)] for path, values in vary.grid.items()]
    if vary.zip:
        zipped = {path: _values(values) for path, values in vary.zip.items()}
        lengths = {len(values) for values in zipped.values()}
        if len(lengths) > 1:
            counts = ", ".join(f"{path}: {len(values)}" for path, values in zipped.items())
            raise SpecError("vary.zip", f"the zipped paths have different numbers of values ({counts})", "give each the same number of values")
        axes.append([{path: values[k] for path, values in zipped.items()} for k in range(lengths.pop())])
    if vary.latin_hypercube is not None:
        axes.append(vary.latin_hypercube.points())
    if not axes:
        raise SpecError("vary", "names nothing to vary", "give vary.grid, vary.zip or vary.latin_hypercube, e.g. grid: {payloads.0.mass: [1, 2, 3]}")
    return axes


def _values(values: list | ValueRange) -> list:
    return values.values() if isinstance(values, ValueRange) else values


def _fields(vary: Vary) -> list[tuple[str, str]]:
    """(study field, path) of every varied path; a path varied twice is refused."""
    fields = [(f"vary.grid.{p}", p) for p in vary.grid] + [(f"vary.zip.{p}", p) for p in vary.zip]
    if vary.latin_hypercube is not None:
        fields += [(f"vary.latin_hypercube.ranges.{p}", p) for p in vary.latin_hypercube.ranges]
    seen = set()
    for field, path in fields:
        if path in seen:
            raise SpecError(field, f"'{shown(path)}' is varied twice in the study", "vary each path in one place only")
        seen.add(path)
    for field, values in [(f"vary.grid.{p}", v) for p, v in vary.grid.items()] + [(f"vary.zip.{p}", v) for p, v in vary.zip.items()]:
        if isinstance(values, list) and not values:
            raise SpecError(field, "is an empty list", "give at least one value")
    return fields


def _locate(data: dict, path: str, field: str) -> tuple[dict | list, str | int]:
    """(container, key) of a dotted path in the spec's mapping, or a one-line error naming `field`."""
    parts = path.split(".")
    node: Any = data
    for k, part in enumerate(parts):
        where = ".".join(parts[:k]) or "the spec"
        if isinstance(node, dict):
            if part not in node:
                raise SpecError(field, f"{shown(where)} has no field '{shown(part)}' in the base spec", f"use one of {sorted(map(str, node))}, or write the field into the base spec first")
            key: str | int = part
        elif isinstance(node, list):
            key = _list_index(node, part, where, field)
        else:
            raise SpecError(field, f"{shown(where)} is a value ({shown(node)}) in the base spec, not a mapping or a list", f"end the path at {shown(where)}")
        if k == len(parts) - 1:
            return node, key
        node = node[key]
    raise SpecError(field, "is an empty path", "give a dotted path such as payloads.0.mass")  # pragma: no cover - split never gives no parts


def _list_index(items: list, part: str, where: str, field: str) -> int:
    if part.isdigit():
        if int(part) >= len(items):
            raise SpecError(field, f"{shown(where)} has {len(items)} items in the base spec, no item {part}", f"give an index from 0 to {len(items) - 1}")
        return int(part)
    names = [item.get("name") for item in items if isinstance(item, dict)]
    if part not in names:
        raise SpecError(field, f"{shown(where)} has no item named '{shown(part)}' in the base spec", f"give an index or one of {names}")
    return names.index(part)


def _short(value) -> str:
    """A value as a case's name shows it: numbers to four significant digits."""
    if isinstance(value, float):
        return f"{value:.4g}"
    return shown(value) if not isinstance(value, str) else value


def _study_error(error: ValidationError) -> SpecError:
    """The first pydantic error as a one-line error naming the study field."""
    errors = error.errors()
    first = errors[0]
    if "list[any]" in first["loc"] and isinstance(first.get("input"), dict):  # a range written wrong: say what is wrong with the range
        first = next((e for e in errors if "ValueRange" in e["loc"]), first)
    loc = [str(p) for p in first["loc"] if p not in ("list[any]", "ValueRange")]  # the union's member names
    field = ".".join(loc) or "study"
    if first["type"] == "missing":
        return SpecError(field, "is missing", "add this field to the study file")
    if first["type"] == "extra_forbidden":
        return SpecError(field, "is not a known field", "remove it or check its spelling (a study has name, spec, vary, run, pareto)")
    if loc[:2] in (["vary", "grid"], ["vary", "zip"]) and len(loc) == 3:
        return SpecError(field, f"{shown(first.get('input'))} is neither a list of values nor a range", "give a list, e.g. [1, 2, 3], or {start: 1, stop: 3, num: 3}")
    if first["type"] == "value_error":  # one of the study's own checks: its message says the fix
        return SpecError(field, first["msg"].removeprefix("Value error, "))
    if loc[:1] == ["pareto"]:
        return SpecError(field, first["msg"].lower(), f"choose among {list(OBJECTIVES)}")
    return SpecError(field, first["msg"].lower(), "fix its value")
