"""Fuzzing the bundled specs: every mutated spec either loads or fails with one line of the project's
own error (`ComorphError`), within a time budget; any other exception fails the test.

Families (issue 13): wrong types, bad numbers (nan, inf, huge, negative, zero), deletions,
duplicates, undefined references, YAML tags, alias bombs, deep nesting, random bytes, numbers of
thousands of digits, bad side files (plan files, and specs a multi-task spec refers to). Each case
goes the way `comorph optimize` goes (`load_spec` of a file), and for a sample on to the problem
(`problem_from_spec`, which builds the robot, the plan and the CasADi functions; nothing is
solved). Hypothesis runs derandomized (fixed cases, the same on every machine): LOAD_CASES
validation cases and BUILD_CASES building cases. Each test prints its tally and the mutations it
made (`pytest -s tests/test_spec_fuzz.py`); measured here (2-core machine shared with other jobs):

    spec fuzz, validation: 300 cases: 55 loaded, 245 one-line errors, 0 other exceptions (19.6 s)
    spec fuzz, building: 80 cases: 12 loaded, 68 one-line errors, 0 other exceptions (4.9 s)

On main before issue 13 the validation test found six distinct tracebacks within its first cases
(a spec that is not UTF-8, a lone surrogate echoed, a 5000-character echo, a task referring to its
own spec, ...).
"""

from __future__ import annotations

import copy
import random
import shutil
import signal
import time
import warnings
from collections import Counter
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import comorph
from comorph.errors import ComorphError
from comorph.examples import bundled_specs
from comorph.plan.from_spec import plan_from_spec

LOAD_CASES = 300
BUILD_CASES = 80
LOAD_BUDGET_S = 10.0  # per case, on a loaded machine; a spec loads in 0.02-0.3 s
BUILD_BUDGET_S = 60.0  # building the largest bundled problem (Tetrabot, both gaits) takes 3-6 s
MESSAGE_LIMIT = 1500  # characters: a field, a problem and a fix, each cut short by SpecError

SPECS = {f"{path.parent.name}/{path.name}": path for path in bundled_specs()}
TEXTS = {name: path.read_text() for name, path in SPECS.items()}
DATA = {name: yaml.safe_load(text) for name, text in TEXTS.items()}
# Building is seconds for the legged robots and 0.1 s for the arms: the sample leans on the arms.
BUILD_SPECS = ["manipulator_linear/spec.yaml", "fourbar_arm/spec.yaml"] * 3 + ["quadruped_servo/paper.yaml"] * 2 + ["quadruped_linear/fast.yaml", "tetrabot/rolling.yaml"]
PLAN_SPEC = "quadruped_servo/paper.yaml"  # its gait, written out as a plan file, is what gets mutated
REFERENCE_SPEC = "tetrabot/both.yaml"  # its tasks refer to rolling.yaml and walking.yaml

WRONG_TYPES = ["text", "", [], {}, [1, "a"], {"x": 1}, True, None, 3, -7.5, "\ud800", "a\nb", "[/] x" * 3, "x" * 5000]
BAD_NUMBERS = [float("nan"), float("inf"), -float("inf"), 1e308, -1e308, 2**63, 10**30, -1, 0, -0.0, 1e-300, 1e5, 1e9]
TAGS = [
    "!!python/object/apply:os.mkdir ['{marker}']",  # would create the marker if a tag ever ran
    "!!python/name:os.system",
    "!!binary aGVsbG8=",
    "!!set {a, b}",
    "!!timestamp 2001-12-14",
    "!!float 1",
    "!!int x",
    "!custom value",
    "!!str 1",
    "!!omap [a: 1]",
]
DATA_FAMILIES = ["wrong type", "bad number", "deletion", "duplicate", "undefined reference"]
TEXT_FAMILIES = ["yaml tag", "alias bomb", "deep nesting", "random bytes", "long number"]
SIDE_FAMILIES = ["plan file", "task reference"]

tally: dict[str, Counter] = {"validation": Counter(), "building": Counter()}  # outcomes
families: dict[str, Counter] = {"validation": Counter(), "building": Counter()}  # mutations made


@pytest.fixture(scope="module")
def examples(tmp_path_factory) -> Path:
    """A copy of the bundled examples, where each case writes its files."""
    root = tmp_path_factory.mktemp("fuzz") / "examples"
    shutil.copytree(Path(next(iter(SPECS.values()))).parents[1], root)
    return root


@pytest.fixture(scope="module")
def plan_data() -> dict:
    """The plan file (YAML data) of the servo quadruped's gait."""
    plan = plan_from_spec(comorph.load_spec(SPECS[PLAN_SPEC]))
    feet = plan.contact_names
    return {
        "base_position": plan.base_position.tolist(),
        "feet": {f: plan.targets[f].tolist() for f in feet},
        "contacts": {f: plan.contacts[f].astype(int).tolist() for f in feet},
    }


def _paths(node, prefix=()):
    for key, value in (node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()):
        yield prefix + (key,)
        yield from _paths(value, prefix + (key,))


def _at(node, path):
    for key in path:
        node = node[key]
    return node


def mutate_data(data, draw) -> str:
    """One data-level mutation in place; returns its family."""
    family = draw(st.sampled_from(DATA_FAMILIES))
    paths = list(_paths(data))
    if family == "undefined reference":
        paths = [p for p in paths if isinstance(_at(data, p), str)] or paths
    path = paths[draw(st.integers(0, 10**6)) % len(paths)]
    parent, key = _at(data, path[:-1]), path[-1]
    if family == "wrong type":
        parent[key] = copy.deepcopy(draw(st.sampled_from(WRONG_TYPES)))
    elif family == "bad number":
        parent[key] = draw(st.sampled_from(BAD_NUMBERS))
    elif family == "deletion":
        del parent[key]
    elif family == "duplicate":  # a list entry twice (a name defined twice), else a key under a new name
        if isinstance(parent, list):
            parent.insert(key, copy.deepcopy(parent[key]))
        else:
            parent[f"{key}_again"] = copy.deepcopy(parent[key])
    else:
        parent[key] = "undefined_name"
    return family


def mutate_text(text: str, draw, marker: Path, families: Counter) -> bytes:
    """One text-level mutation: a scalar value replaced by a tag, an alias bomb or deep nesting,
    or random bytes spliced in (or the whole file random)."""
    family = draw(st.sampled_from(TEXT_FAMILIES))
    families[family] += 1
    lines = text.splitlines()
    if family == "random bytes":
        if draw(st.booleans()):
            return draw(st.binary(max_size=256))
        raw = text.encode()
        at = draw(st.integers(0, len(raw)))
        return raw[:at] + draw(st.binary(min_size=1, max_size=16)) + raw[at:]
    scalars = [k for k, line in enumerate(lines) if ": " in line and not line.lstrip().startswith("#") and not line.rstrip().endswith(":")]
    k = scalars[draw(st.integers(0, 10**6)) % len(scalars)]
    if family == "yaml tag":
        value = draw(st.sampled_from(TAGS)).replace("{marker}", str(marker))
    elif family == "alias bomb":
        levels = draw(st.integers(1, 9))
        value = "[&a0 [x, x, x, x, x, x, x, x, x], " + ", ".join(f"&a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, levels + 1)) + "]"
    elif family == "long number":  # Python reads at most 4300 digits of an integer
        value = "9" * draw(st.integers(1, 20_000)) + draw(st.sampled_from(["", ".5", "e5"]))
    else:  # deep nesting
        depth = draw(st.integers(1, 3000))
        value = "[" * depth + "]" * depth if draw(st.booleans()) else "{a: " * depth + "1" + "}" * depth
    key = lines[k].split(": ", 1)[0]
    lines[k] = f"{key}: {value}"
    return ("\n".join(lines) + "\n").encode()


def side_file_case(draw, examples: Path, plan: dict, families: Counter) -> tuple[str, bytes]:
    """A spec whose side file is bad: a plan file (mutated YAML or CSV, or a wrong path), or a
    referenced spec (itself, a cycle, a mutated copy, a file that is not a spec)."""
    if draw(st.sampled_from(SIDE_FAMILIES)) == "plan file":
        spec, name = copy.deepcopy(DATA[PLAN_SPEC]), PLAN_SPEC
        folder = examples / name.split("/")[0]
        del spec["task"]["gait"]
        kind = draw(st.sampled_from(["yaml", "csv", "path"]))
        families[f"plan file ({kind})"] += 1
        if kind == "yaml":
            data = copy.deepcopy(plan)
            mutate_data(data, draw)
            (folder / "fuzz_plan.yaml").write_text(yaml.safe_dump(data))
            spec["task"]["plan_file"] = "fuzz_plan.yaml"
        elif kind == "csv":
            (folder / "fuzz_plan.csv").write_bytes(_mutated_csv(plan, draw))
            spec["task"]["plan_file"] = "fuzz_plan.csv"
        else:
            spec["task"]["plan_file"] = draw(st.sampled_from(["nowhere.yaml", ".", "fuzz.yaml", "README.md", "/dev/null", "spec.yaml", "\x00.csv"]))
        return name, yaml.safe_dump(spec).encode()
    spec, name = copy.deepcopy(DATA[REFERENCE_SPEC]), REFERENCE_SPEC
    folder = examples / name.split("/")[0]
    kind = draw(st.sampled_from(["itself", "cycle", "mutated", "not a spec"]))
    families[f"task reference ({kind})"] += 1
    if kind == "itself":
        spec["tasks"]["rolling"] = {"spec": "fuzz.yaml"}
    elif kind == "cycle":  # fuzz.yaml -> fuzz_other.yaml -> fuzz.yaml
        other = copy.deepcopy(spec)
        other["tasks"]["rolling"] = {"spec": "fuzz.yaml"}
        (folder / "fuzz_other.yaml").write_text(yaml.safe_dump(other))
        spec["tasks"]["rolling"] = {"spec": "fuzz_other.yaml"}
    elif kind == "mutated":
        other = copy.deepcopy(DATA["tetrabot/rolling.yaml"])
        mutate_data(other, draw)
        (folder / "fuzz_other.yaml").write_text(yaml.safe_dump(other))
        spec["tasks"]["rolling"] = {"spec": "fuzz_other.yaml"}
    else:
        spec["tasks"]["rolling"] = {"spec": draw(st.sampled_from(["README.md", ".", "/dev/null", "nowhere.yaml"]))}
    return name, yaml.safe_dump(spec).encode()


def _mutated_csv(plan: dict, draw) -> bytes:
    feet = list(plan["feet"])
    header = ["base_x", "base_y", "base_z"] + [f"{f}_{a}" for f in feet for a in ("x", "y", "z", "contact")]
    rows = [[*plan["base_position"][i], *[v for f in feet for v in (*plan["feet"][f][i], plan["contacts"][f][i])]] for i in range(len(plan["base_position"]))]
    table = [header] + [[repr(float(v)) for v in row] for row in rows]
    kind = draw(st.sampled_from(["cell", "drop column", "drop row", "short row", "bytes"]))
    if kind == "cell":
        i, j = draw(st.integers(1, len(table) - 1)), draw(st.integers(0, len(header) - 1))
        table[i][j] = draw(st.sampled_from(["", "nan", "inf", "x", "1e400", "-1e308", "2"]))
    elif kind == "drop column":
        j = draw(st.integers(0, len(header) - 1))
        table = [row[:j] + row[j + 1 :] for row in table]
    elif kind == "drop row":
        del table[draw(st.integers(1, len(table) - 1))]
    elif kind == "short row":
        table[draw(st.integers(1, len(table) - 1))].pop()
    text = ("\n".join(",".join(row) for row in table) + "\n").encode()
    if kind == "bytes":
        at = draw(st.integers(0, len(text)))
        text = text[:at] + draw(st.binary(min_size=1, max_size=8)) + text[at:]
    return text


class OverBudget(BaseException):
    """A case over its time budget (a BaseException, so that no `except Exception` swallows it)."""


@contextmanager
def budget(seconds: float):
    """Fail a case that takes longer than `seconds` (a hang), instead of waiting for it forever."""

    def expire(signum, frame):
        raise OverBudget(f"over the {seconds} s budget")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def run_case(path: Path, build: bool, seconds: float, counts: Counter) -> None:
    """What `comorph optimize` does with the file up to building its problem: the spec loads (and
    builds), or fails with one printable line of ComorphError. Anything else propagates."""
    with warnings.catch_warnings(), budget(seconds):
        warnings.simplefilter("ignore")  # implausible magnitudes warn, by design
        try:
            spec = comorph.load_spec(path)
            if build:
                comorph.problem_from_spec(spec)
        except ComorphError as error:
            message = str(error)
            assert "\n" not in message and "\r" not in message, message[:300]
            assert len(message) <= MESSAGE_LIMIT, f"{len(message)} characters: {message[:300]}"
            message.encode("utf-8")  # printable: no lone surrogates
            counts["one-line errors"] += 1
            return
    counts["loaded"] += 1


def draw_case(draw, examples: Path, plan: dict, kinds: list[str], specs: list[str], families: Counter) -> Path:
    """Write one fuzzed spec (and its side files) into the examples' copy; return its path."""
    kind = draw(st.sampled_from(kinds))
    if kind == "side file":
        name, content = side_file_case(draw, examples, plan, families)
    else:
        name = draw(st.sampled_from(specs))
        if kind == "data":
            data = copy.deepcopy(DATA[name])
            for _ in range(draw(st.integers(1, 2))):
                families[mutate_data(data, draw)] += 1
            content = yaml.safe_dump(data).encode()  # non-ASCII escaped: "\ud800" stays a lone surrogate
        else:
            content = mutate_text(TEXTS[name], draw, examples / "tag_ran", families)
    path = examples / name.split("/")[0] / "fuzz.yaml"
    path.write_bytes(content)
    return path


SETTINGS = dict(derandomize=True, database=None, deadline=None, suppress_health_check=list(HealthCheck))


def _report(stage: str, seconds: float) -> Counter:
    counts = tally[stage]
    total = sum(counts.values())
    print(f"spec fuzz, {stage}: {total} cases: {counts['loaded']} loaded, {counts['one-line errors']} one-line errors, 0 other exceptions ({seconds:.1f} s)")
    print("  mutations: " + ", ".join(f"{family} {n}" for family, n in sorted(families[stage].items())))
    return counts


def test_fuzzed_specs_load_or_fail_in_one_line(examples, plan_data):
    @settings(max_examples=LOAD_CASES, **SETTINGS)
    @given(st.data())
    def case(data):
        path = draw_case(data.draw, examples, plan_data, ["data", "data", "text", "side file"], list(SPECS), families["validation"])
        run_case(path, build=False, seconds=LOAD_BUDGET_S, counts=tally["validation"])
        assert not (examples / "tag_ran").exists(), "a YAML tag ran code"

    start = time.perf_counter()
    tally["validation"].clear(), families["validation"].clear()
    case()
    counts = _report("validation", time.perf_counter() - start)
    # The fuzzer reaches both outcomes, and hypothesis ran every case (it stops early on a failure).
    assert counts["loaded"] > 0 and counts["one-line errors"] > LOAD_CASES // 2
    assert sum(counts.values()) >= LOAD_CASES


def test_fuzzed_specs_build_or_fail_in_one_line(examples, plan_data):
    @settings(max_examples=BUILD_CASES, **SETTINGS)
    @given(st.data())
    def case(data):
        path = draw_case(data.draw, examples, plan_data, ["data", "data", "data", "side file"], BUILD_SPECS, families["building"])
        run_case(path, build=True, seconds=BUILD_BUDGET_S, counts=tally["building"])

    start = time.perf_counter()
    tally["building"].clear(), families["building"].clear()
    case()
    counts = _report("building", time.perf_counter() - start)
    assert counts["loaded"] > 0 and counts["one-line errors"] > 0
    assert sum(counts.values()) >= BUILD_CASES


def test_the_case_budget_stops_a_hang():
    """The per-case budget really interrupts a case that does not end."""
    with pytest.raises(OverBudget):
        with budget(0.2):
            while True:
                np.sqrt(random.random())
