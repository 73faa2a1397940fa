"""The monolithic NLP (IPOPT): the same constraints as the problem, and a valid, lower-peak result."""

import json
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

import comorph
from comorph.examples import bundled_specs
from comorph.solve.nlp import NLPOptions, NLPStopReason, solve_peak_force_nlp, symbolic_constraints
from conftest import SPATIAL_ARM, perturbed_point
from conftest import SPECS as TEST_SPECS
from pinocchio_reference import SpecReference
from test_optimize import independent_check

SPECS = [*bundled_specs(), SPATIAL_ARM, TEST_SPECS / "mixed_arm.yaml"]
IDS = [p.parent.name if p.name == "spec.yaml" else p.stem for p in SPECS]
# IPOPT runs on the arms here (well under a second each); the quadruped's (15 s) is in benchmarks/.
ARMS = [p for p in bundled_specs() if p.parent.name in ("manipulator_linear", "fourbar_arm")]


@pytest.mark.parametrize("spec_path", SPECS, ids=IDS)
def test_symbolic_constraints_equal_the_problems_at_a_generic_point(spec_path):
    problem = comorph.problem_from_spec(comorph.load_spec(spec_path))
    constraints = symbolic_constraints(problem)
    evaluate = ca.Function("constraints", [constraints.x], [constraints.residuals, constraints.margins])
    x = perturbed_point(problem, np.random.default_rng(1), scale=0.02)
    residuals, margins = (v.full().ravel() for v in evaluate(x))
    assert np.allclose(residuals, problem.equalities.calc(x), rtol=1e-12, atol=1e-9)
    assert np.allclose(margins, problem.inequalities.calc(x), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("pin_design", [False, True], ids=["co-design", "motion-only"])
@pytest.mark.parametrize("spec_path", ARMS, ids=[p.parent.name for p in ARMS])
def test_ipopt_result_satisfies_every_constraint_and_does_not_raise_the_peak(spec_path, pin_design):
    problem = comorph.problem_from_spec(comorph.load_spec(spec_path))
    x0 = problem.initial_guess()
    result = solve_peak_force_nlp(problem, x0, NLPOptions(pin_design=pin_design))
    assert result.stop_reason is NLPStopReason.SOLVED, result.message
    # Re-checked from the spec alone with the Pinocchio twin, not by the NLP or the problem: every
    # spec limit, the hand on its targets, the forces balancing the dynamics at every frame.
    reference = independent_check(spec_path, result.x)
    # One actuator per joint: the forces the motion needs follow from the twin's dynamics, and the
    # reported peak is theirs; it is no higher than the initial motion's, re-derived the same way.
    needed = reference.required_peak(problem, result.x)
    assert result.peak_actuator_force == pytest.approx(needed, rel=1e-7)
    assert needed <= SpecReference(comorph.load_spec(spec_path)).required_peak(problem, x0) * (1 + 1e-9)
    if pin_design:
        assert np.array_equal(problem.layout.design(result.x), problem.layout.design(x0))
    else:  # co-design moves the design, and the spec-built twin of the new design is what was checked
        assert not np.allclose(problem.layout.design(result.x), problem.layout.design(x0))


def test_cli_solver_ipopt_records_one_iteration(tmp_path):
    out = tmp_path / "ipopt"
    run = subprocess.run([sys.executable, "-m", "comorph", "optimize", "--solver", "ipopt", "--mode", "motion", "--out", str(out)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    history = [json.loads(line) for line in (out / "history.jsonl").read_text().splitlines()]
    result = json.loads((out / "result.json").read_text())
    assert len(history) == result["iterations"] == 1
    assert result["status"] == "finished" and result["stop_reason"] == NLPStopReason.SOLVED.value
    assert result["final"]["peak_actuator_force"] < result["initial"]["peak_actuator_force"]
    assert result["final"]["design"] == result["initial"]["design"]
    problem = comorph.problem_from_spec(comorph.load_spec(out / "spec.yaml"))
    x = np.array(result["x_final"])
    reference = independent_check(out / "spec.yaml", x)
    assert result["final"]["peak_actuator_force"] == pytest.approx(reference.required_peak(problem, x), rel=1e-7)


def test_cli_solver_ipopt_refuses_parameter_mode_in_one_line(tmp_path):
    run = subprocess.run(
        [sys.executable, "-m", "comorph", "optimize", "--solver", "ipopt", "--mode", "param", "--param", "link1_length", "--delta", "0.001", "--out", str(tmp_path / "x")],
        capture_output=True, text=True,
    )
    assert run.returncode == 2
    assert run.stderr.strip().startswith("error:") and "--mode force" in run.stderr and "Traceback" not in run.stderr
    assert not (tmp_path / "x").exists()
