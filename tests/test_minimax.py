"""The minimax force-driven strategy: one step lowers every force near the peak; every iteration is valid."""

import numpy as np
import pytest
import scipy.sparse as sp

from comorph import EditMode, OptimizeOptions
from comorph.errors import ComorphError
from comorph.examples import bundled_specs
from comorph.problem.between_forces import peak_candidates
from comorph.solve import minimax
from comorph.solve.active_set import LeastNormQP
from comorph.solve.edit_step import Linearization
from comorph.solve.minimax import second_order_errors, solve_minimax_step
from comorph.solve.optimize import optimize_minimax
from comorph.solve.retraction import retract
from conftest import TRANSCRIPTIONS, problem_in
from test_optimize import independent_check

# The arms: a minimax step on the quadrupeds takes 0.1-2 s (see benchmarks/RESULTS.md).
SPECS = [p for p in bundled_specs() if p.parent.name in ("manipulator_linear", "fourbar_arm")]
IDS = [p.parent.name for p in SPECS]


@pytest.mark.parametrize("transcription", TRANSCRIPTIONS)
@pytest.mark.parametrize("spec_path", SPECS, ids=IDS)
def test_one_step_brings_every_force_within_the_band_to_first_order(spec_path, transcription):
    problem = problem_in(spec_path, transcription)
    x0 = problem.initial_guess()
    peak = problem.peak_actuator_force(x0)
    lin = Linearization.at(problem, x0)
    step = solve_minimax_step(problem, lin, x0, rate=0.01)
    assert step.dx is not None and step.fraction == 1.0
    band = (1 - 0.01) * peak
    # The linearised step: residuals stay zero, every force within the band, nothing pinned.
    assert np.abs(lin.r + lin.A1 @ step.dx).max() <= 1e-7
    assert np.abs(problem.layout.tau(x0 + step.dx)).max() <= band * (1 + 1e-9)
    # After the retraction only second-order drift remains.
    x1 = retract(problem, x0 + step.dx)
    assert problem.constraint_error(x1) <= 1e-6
    assert problem.peak_actuator_force(x1) <= band + 1e-3 * peak


@pytest.mark.parametrize("spec_path", SPECS, ids=IDS)
def test_a_step_corrected_to_second_order_lands_on_its_band(spec_path):
    """A 10 % cut is far enough for the dynamics' curvature to show: the first-order step ends off
    the equalities (E 1e-4 to 0.15) and its forces off the band; corrected, x + dx is on the
    equalities to E <= 1e-8, every force near the peak within 0.1 % of the cut of its band, every
    inequality holds, and the retraction barely moves it."""
    problem = problem_in(spec_path, "hermite")
    x0 = problem.initial_guess()
    lin = Linearization.at(problem, x0)
    step = solve_minimax_step(problem, lin, x0, rate=0.1)
    assert step.dx is not None and step.fraction == 1.0 and step.corrected is not None
    dx = step.corrected()
    peak = problem.peak(x0).force
    band, cut = 0.9 * peak, 0.1 * peak
    first_order = problem.constraint_error(x0 + step.dx)
    assert first_order > 1e-5
    assert problem.constraint_error(x0 + dx) <= max(1e-8, 1e-6 * first_order)
    assert problem.inequality_violation(x0 + dx) <= 1e-9
    assert problem.peak(x0 + dx).force <= band + 1e-3 * cut
    x1 = retract(problem, x0 + dx)
    assert np.abs(x1 - (x0 + dx)).max() <= 1e-3 * np.abs(step.dx).max()
    assert problem.peak(x1).force <= band + 1e-3 * cut


def test_a_correction_the_active_set_qp_cannot_solve_ends_the_corrections_without_clarabel(monkeypatch):
    """The corrections only refine a step already found: when the active-set QP fails on one, the
    last answer stands and no fallback solver is started (Clarabel ran for minutes on a walk)."""
    problem = problem_in(SPECS[0], "hermite")
    x0 = problem.initial_guess()
    lin = Linearization.at(problem, x0)
    solve, calls = LeastNormQP.solve, []

    def first_only(self, *args, **kwargs):  # the step's own QP is solved, every correction fails
        calls.append(1)
        return solve(self, *args, **kwargs) if len(calls) == 1 else None

    fallbacks = []
    monkeypatch.setattr(LeastNormQP, "solve", first_only)
    monkeypatch.setattr(minimax, "solve_qp_quietly", lambda *args, **kwargs: fallbacks.append(1))
    step = solve_minimax_step(problem, lin, x0, rate=0.1)
    assert step.dx is not None and step.fraction == 1.0
    assert not second_order_errors(problem, lin, x0, step.dx, peak_candidates(problem, x0, 0.3), 0.9 * problem.peak(x0).force).landed
    dx = step.corrected()
    assert len(calls) == 2 and not fallbacks  # one correction tried, by the active set only
    assert np.array_equal(dx, step.dx)


@pytest.mark.parametrize("transcription", TRANSCRIPTIONS)
@pytest.mark.parametrize("spec_path", SPECS, ids=IDS)
def test_every_accepted_iteration_is_valid_and_the_peak_falls_monotonically(spec_path, transcription):
    problem = problem_in(spec_path, transcription)
    x0 = problem.initial_guess()
    accepted = []
    result = optimize_minimax(problem, x0, OptimizeOptions(iterations=20), on_iteration=lambda record, x: accepted.append(x.copy()))
    assert len(accepted) == len(result.history) > 0
    for x in accepted:
        independent_check(spec_path, x, transcription)  # at every node of its transcription
    peaks = [problem.peak_actuator_force(x0)] + [record.peak_actuator_force for record in result.history]
    assert all(later < earlier for earlier, later in zip(peaks, peaks[1:]))


def test_motion_mode_keeps_the_design_and_parameter_mode_is_refused(manipulator, manipulator_x0):
    result = optimize_minimax(manipulator, manipulator_x0, OptimizeOptions(mode=EditMode.MOTION, iterations=10))
    assert np.array_equal(manipulator.layout.design(result.x), manipulator.layout.design(manipulator_x0))
    assert manipulator.peak_actuator_force(result.x) < manipulator.peak_actuator_force(manipulator_x0)
    with pytest.raises(ComorphError, match="mode force or motion"):
        optimize_minimax(manipulator, manipulator_x0, OptimizeOptions(mode=EditMode.PARAMETER, parameter="link1_length", delta=0.001))


def test_the_cli_runs_the_minimax_strategy(tmp_path):
    import json
    import subprocess
    import sys

    run = subprocess.run([sys.executable, "-m", "comorph", "optimize", "--strategy", "minimax", "--iterations", "5", "--no-report", "--out", str(tmp_path)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    history = [json.loads(line) for line in (tmp_path / "history.jsonl").read_text().splitlines()]
    assert history and all(h["request"].startswith("every actuator force within") for h in history)
    peaks = [h["peak_actuator_force"] for h in history]
    assert all(b < a for a, b in zip(peaks, peaks[1:]))  # minimax steps must lower the peak


def test_the_two_rows_of_a_fixed_variable_that_drifted_pin_it_back_on_its_bound():
    """A variable with equal bounds (Tetrabot's plan scale, fixed at 1) that the retraction left
    1.4e-11 above them: one of its rows starts inside by 1.4e-11, the other outside. Asking the
    first only not to get worse and the second to be repaired made every step's QP infeasible by
    1.4e-11 (the active set cycled, Clarabel gave up after 26 s); both end on the bound."""
    from comorph.solve.edit_step import inequality_margins

    drift = 1.4e-11
    g = np.array([drift, -drift, 0.5, -1e-12])  # x - lower, upper - x, an ordinary row, a row no variable enters
    A2z = sp.csr_matrix(np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]))
    margins = inequality_margins(g, A2z, fixed=np.array([True, True, False, False]), margin=1e-4)
    # Each row asks g + A2z dz >= margin: the fixed pair pins dz[0] to -drift, the others are met.
    lower, upper = margins[0] - g[0], g[1] - margins[1]
    assert lower <= upper and lower == pytest.approx(-drift, abs=1e-20)
    assert margins[2] == 1e-4 and g[3] - margins[3] >= 0.0  # a row that cannot move only does not get worse
