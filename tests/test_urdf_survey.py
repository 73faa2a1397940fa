"""The URDF survey over example-robot-data (benchmarks/urdf_survey.py): every URDF that Pinocchio
loads either imports (prismatic joints moving, <mimic> joints folded), matches Pinocchio's
dynamics and builds the problem `comorph optimize` builds (also with a fixed joint's offset as a
design parameter), or is refused with one line that names the URDF element; and the README's
table is the survey's."""

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]


def load_survey():
    spec = importlib.util.spec_from_file_location("urdf_survey", ROOT / "benchmarks" / "urdf_survey.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


survey = load_survey()
ROBOTS = survey.example_robot_data_robots()


@pytest.mark.slow
@pytest.mark.skipif(ROBOTS is None, reason="example-robot-data is not installed (pip install '.[test]' has it)")
def test_every_example_robot_data_urdf_imports_and_matches_or_is_refused_with_one_line():
    rows = survey.survey(ROBOTS)
    loaded = [r for r in rows if r.outcome != "not loaded by Pinocchio"]
    assert len(loaded) >= 60  # example-robot-data 6.0.0 ships 69 URDFs, 68 of which Pinocchio loads
    for row in loaded:
        if row.outcome == "imported":
            assert row.matches, row
        else:
            assert row.outcome == "refused" and "\n" not in row.message, row
            assert row.message.startswith(("link '", "joint '", "robot '")), row.message  # names the URDF element
    imported = [r for r in loaded if r.outcome == "imported"]
    assert len(imported) >= 55 and sum(bool(r.design_joint) and not r.design_refused for r in imported) >= 45
    # Prismatic joints move on linear motors and <mimic> joints fold onto their joint (Panda's two
    # fingers: one moving, one folded onto it); nothing is held fixed by default.
    assert sum(r.prismatic for r in imported) >= 10 and sum(r.folded for r in imported) >= 40 and not any(r.held for r in imported)
    panda = next(r for r in imported if r.urdf.endswith("/panda.urdf"))
    assert (panda.joints, panda.prismatic, panda.folded) == (9, 2, 1) and panda.matches
    for row in imported:
        if row.design_refused:
            assert "\n" not in row.design_problem and row.design_problem.startswith(("refused: link '", "refused: joint '")), row
    if survey.distribution("example-robot-data").version == "6.0.0":  # the version the README's table was measured on
        assert survey.table(rows) in (ROOT / "README.md").read_text(), "rerun benchmarks/urdf_survey.py and paste its table into the README"
