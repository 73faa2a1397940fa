"""Where the bundled example specs are: inside the installed package, or in the source tree."""

from __future__ import annotations

from pathlib import Path

DEFAULT_EXAMPLE = "manipulator_linear"


def examples_directory() -> Path:
    installed = Path(__file__).parent / "examples"  # wheel: force-included by pyproject.toml
    if installed.is_dir():
        return installed
    return Path(__file__).resolve().parents[2] / "examples"  # editable install or source checkout


def bundled_spec(name: str = DEFAULT_EXAMPLE, task: str = "spec.yaml") -> Path:
    return examples_directory() / name / task


def bundled_specs() -> list[Path]:
    """Every spec of every bundled example (each example is a folder of one YAML per task)."""
    return sorted(examples_directory().glob("*/*.yaml"))
