"""Where the bundled example specs are (inside the installed package, or in the source tree), what
each is, and copying one out to edit (`comorph examples`)."""

from __future__ import annotations

import shutil
from pathlib import Path

from comorph.errors import ComorphError

DEFAULT_EXAMPLE = "manipulator_linear"
STUDY_FILE = "study.yaml"  # an example's design study (comorph sweep): a YAML file that is not a spec


def examples_directory() -> Path:
    installed = Path(__file__).parent / "examples"  # wheel: force-included by pyproject.toml
    if installed.is_dir():
        return installed
    return Path(__file__).resolve().parents[2] / "examples"  # editable install or source checkout


def bundled_spec(name: str = DEFAULT_EXAMPLE, task: str = "spec.yaml") -> Path:
    return examples_directory() / name / task


def bundled_specs() -> list[Path]:
    """Every spec of every bundled example (each example is a folder of one YAML per task, and
    perhaps a study.yaml, which is not a spec)."""
    return sorted(p for p in examples_directory().glob("*/*.yaml") if p.name != STUDY_FILE)


def example_names() -> list[str]:
    """The bundled examples: one folder each, with a README."""
    return sorted(p.parent.name for p in examples_directory().glob("*/README.md"))


def example_summary(name: str) -> str:
    """The example's one-line description: its README's title after the dash."""
    title = (example_directory(name) / "README.md").read_text(encoding="utf-8").splitlines()[0]
    return title.lstrip("# ").split(" — ", 1)[-1].strip()


def example_directory(name: str) -> Path:
    if name not in example_names():
        raise ComorphError(f"examples: no bundled example '{name}'; use one of {example_names()} (comorph examples lists them)")
    return examples_directory() / name


def copy_example(name: str, destination: str | Path | None = None) -> Path:
    """Copy example `name` (its specs, side files and README) to `destination` (default: ./name),
    which must not exist yet; returns the folder written."""
    source = example_directory(name)
    target = Path(destination) if destination is not None else Path(name)
    if target.exists():
        raise ComorphError(f"examples copy: {target} exists; give another DEST (or remove it first)")
    try:
        shutil.copytree(source, target)
    except OSError as error:
        raise ComorphError(f"examples copy: cannot write {target} ({error.strerror}); give a writable DEST") from None
    return target
