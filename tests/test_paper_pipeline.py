"""The paper's pipeline (squared objectives, finite-difference D, SVD null space, SLSQP) against
comorph's step, and its batched finite differences against the reference loop they replace."""

import time

import casadi as ca
import numpy as np
import pytest

import comorph
from comorph.baselines import Evaluation, PaperOptions, PaperPipeline
from comorph.examples import bundled_spec
from comorph.solve.edit_step import Linearization, solve_edit_step
from comorph.solve.nlp import symbolic_constraints
from comorph.solve.strategies import ForceDriven
from conftest import problem_in

# The arms (the legged examples' finite differences take seconds per iteration, see benchmarks/).
ARMS = ["manipulator_linear", "fourbar_arm"]


def paper_problem(spec):
    """The problem of a spec (a path or a Spec) in the paper's frame transcription, whatever the
    spec's default: the paper's pipeline (finite differences over q at the frames) is defined on it only."""
    return problem_in(spec, "frames")


def test_the_paper_pipeline_refuses_the_hermite_transcription():
    with pytest.raises(comorph.ComorphError, match="paper's transcription"):
        PaperPipeline(problem_in(bundled_spec("manipulator_linear"), "hermite"))


def small_biped_spec() -> dict:
    """A floating base on two planar two-joint legs, three frames of a cyclic plan, the right foot
    in swing at the middle frame: every kind of residual set (equation of motion with contact
    forces, feet, base, cyclic motion) in 59 variables, small enough for the reference loop."""

    def leg(side: str, y: float) -> list[dict]:
        joint = {"axis": [0, -1, 0], "lower_deg": -170, "upper_deg": 170}
        return [
            {"name": f"{side}_thigh", "parent": "body", "joint": {**joint, "name": f"{side}_hip", "anchor": "start", "offset": [0.0, y, -0.025]},
             "length": "thigh", "width": 0.02, "height": 0.02, "density": 1000.0},
            {"name": f"{side}_shin", "parent": f"{side}_thigh", "joint": {**joint, "name": f"{side}_knee", "anchor": "end"},
             "length": "shin", "width": 0.02, "height": 0.02, "density": 1000.0},
        ]

    return {
        "name": "small_biped",
        "base": {"name": "body", "type": "floating", "length": 0.1, "width": 0.12, "height": 0.05, "mass": 0.5},
        "parameters": {"thigh": {"value": 0.1, "lower": 0.06, "upper": 0.14}, "shin": {"value": 0.1, "lower": 0.06, "upper": 0.14}},
        "links": leg("l", 0.05) + leg("r", -0.05),
        "end_effectors": [{"name": "l_foot", "link": "l_shin"}, {"name": "r_foot", "link": "r_shin"}],
        "actuators": [{"type": "rotary", "name": f"{joint}_servo", "joint": joint} for joint in ("l_hip", "l_knee", "r_hip", "r_knee")],
        "task": {
            "frames": 3, "duration": 1.0, "cyclic": True, "initial_pose_deg": [-30, 60, -30, 60],
            "base_position": [[0.0, 0.0, 0.16]] * 3, "base_rpy_deg": [[0.0, 0.0, 0.0]] * 3,
            "targets": {"l_foot": [[0.03, 0.05, 0.0]] * 3, "r_foot": [[0.03, -0.05, 0.0], [0.03, -0.05, 0.02], [0.03, -0.05, 0.0]]},
            "contacts": {"l_foot": [1, 1, 1], "r_foot": [1, 0, 1]},
        },
    }


@pytest.fixture(scope="module", params=ARMS)
def arm(request):
    problem = paper_problem(bundled_spec(request.param))
    x0 = problem.initial_guess()
    pipeline = PaperPipeline(problem)
    return problem, x0, pipeline, pipeline.gradient_jacobians(x0)


def exact_hessians(problem, pipeline, x):
    """Hessian of every w_h = |r_h|^2 by CasADi, from the NLP's symbolic residuals (independent of
    the finite differences and of the residual sets' numeric code)."""
    constraints = symbolic_constraints(problem)
    offsets = list(problem.equalities.offsets.values())
    out = []
    for objective in pipeline.objectives:
        rows = (offsets[objective.set_index].start + objective.rows).tolist()
        w = ca.sumsqr(constraints.residuals[rows])
        v = constraints.x[objective.columns.tolist()]
        out.append(ca.Function("h", [constraints.x], [ca.hessian(w, v)[0]])(x).full())
    return out


def test_finite_difference_D_matches_the_exact_hessian_on_the_manifold(arm):
    """D_h = dC_h/dx by nested finite differences (eq. 13); measured error 2e-10 of the largest entry."""
    problem, x0, pipeline, jacobians = arm
    for objective, d, exact in zip(pipeline.objectives, jacobians, exact_hessians(problem, pipeline, x0)):
        assert np.abs(d - exact).max() <= 1e-8 * np.abs(exact).max(), objective.name


def test_finite_difference_D_matches_the_exact_hessian_off_the_manifold():
    """Off the manifold D_h != 2 J^T J; rounding in w ~ 1 over the steps' product costs digits
    (measured 1e-7 of the largest entry)."""
    manipulator = paper_problem(bundled_spec("manipulator_linear"))
    pipeline = PaperPipeline(manipulator)
    x = manipulator.initial_guess() + np.random.default_rng(3).normal(scale=1e-3, size=manipulator.layout.size)
    for objective, d, exact in zip(pipeline.objectives, pipeline.gradient_jacobians(x), exact_hessians(manipulator, pipeline, x)):
        assert np.abs(d - exact).max() <= 1e-6 * np.abs(exact).max(), objective.name


def test_the_rows_of_D_span_the_rows_of_the_residual_jacobian_on_the_manifold(arm):
    """On the manifold D_h = 2 J_h^T J_h: A1 (paper) and A1 (comorph) have the same null space."""
    problem, x0, pipeline, jacobians = arm
    paper = np.vstack([np.zeros((len(o.columns), problem.layout.size)) for o in pipeline.objectives])
    start = 0
    for objective, d in zip(pipeline.objectives, jacobians):
        paper[start:start + len(objective.columns), objective.columns] = d
        start += len(objective.columns)
    ours = problem.equalities.calc_diff(x0)[1].toarray()
    singular = np.linalg.svd(paper, compute_uv=False)
    rank = int(np.sum(singular > pipeline.options.rank_tolerance * singular[0]))
    assert rank == np.linalg.matrix_rank(ours)
    basis = np.linalg.svd(ours, full_matrices=False)[2][:rank]  # row space of comorph's A1
    outside = paper - (paper @ basis.T) @ basis
    assert np.abs(outside).max() <= 1e-7 * np.abs(paper).max()


def test_both_pipelines_take_the_same_force_driven_step(arm):
    """One force-driven step (the peak force -1 %) from the spec's start.

    The steps can differ only by (a) the finite-difference error of D (about 1e-10 of its
    largest entry, first test), which tilts the null space by about that error over the gap in
    A1's singular values (>= 100x here), (b) comorph's -r term, |r| ~ 1e-13 at the start, and
    (c) the QP tolerances (ProxQP 1e-10, SLSQP 1e-14). Measured: 1.5e-5 of the step or less per
    block. A wrong null space (one direction too many or too few, e.g. a rank threshold of 1e-8
    or 1e-13) moves the step by 0.5 % to 80 %, so 1e-4 of each block's largest change separates
    the two cases."""
    problem, x0, pipeline, _ = arm
    request = ForceDriven(rate=0.01).request(problem, x0)
    ours = solve_edit_step(problem, Linearization.at(problem, x0), request)
    paper = pipeline.step(x0, request)
    assert ours.fraction == 1.0 and paper.success, paper.message
    layout = problem.layout
    for index in (layout.design_index, layout.q_index.ravel(), layout.tau_index.ravel()):
        assert np.abs(paper.dx[index] - ours.dx[index]).max() <= 1e-4 * np.abs(ours.dx[index]).max()
    free = layout.size - len(request.pinned)
    assert paper.null_space_dimension == free - np.linalg.matrix_rank(problem.equalities.calc_diff(x0)[1].toarray())


def test_a_paper_iteration_is_retracted_onto_the_manifold_and_lowers_the_peak(arm):
    """The rule asks for the peak -1 %; the retraction re-solves the forces, which moves the peak
    by about 1e-4 of itself (measured). The recorded parts of the iteration are real durations:
    each positive, together no longer than the run that contains them."""
    problem, x0, pipeline, _ = arm
    start = time.perf_counter()
    history = pipeline.run(x0, iterations=1)
    wall = time.perf_counter() - start
    assert len(history) == 1
    assert history[0].constraint_error <= 1e-6 and history[0].inequality_violation <= 1e-9
    assert 0.985 <= history[0].peak_actuator_force / problem.peak_actuator_force(x0) <= 0.995
    timings = history[0].timings
    assert set(timings) == {"jacobian", "svd", "qp", "retraction"}
    assert all(t > 0.0 for t in timings.values()) and sum(timings.values()) <= wall


def relative_difference(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| over max |b| (0 for two empty or zero arrays that agree)."""
    scale = np.abs(b).max(initial=0.0)
    difference = np.abs(a - b).max(initial=0.0)
    return difference / scale if scale > 0.0 else difference


def check_batched_against_reference(problem) -> None:
    """Batched finite differences against the reference loop, at the start and for one force-driven
    step: A1, b = -A1y dy, the null space's projector N N^T and the step. Both evaluate w at the
    same points with the same arithmetic, so everything agrees to round-off (measured: bitwise)."""
    x0 = problem.initial_guess()
    batched = PaperPipeline(problem)
    reference = PaperPipeline(problem, PaperOptions(evaluation=Evaluation.REFERENCE))
    a1_batched, a1_reference = batched.equality_matrix(x0), reference.equality_matrix(x0)
    assert sorted(batched.batched) == list(range(len(problem.equalities.sets)))  # no set fell back to the loop
    assert not reference.batched
    assert relative_difference(a1_batched, a1_reference) <= 1e-12
    request = ForceDriven(rate=0.01).request(problem, x0)
    ours, theirs = batched.step(x0, request, a1=a1_batched), reference.step(x0, request, a1=a1_reference)
    assert relative_difference(ours.rhs, theirs.rhs) <= 1e-12
    assert ours.null_space_dimension == theirs.null_space_dimension
    assert relative_difference(ours.null_space @ ours.null_space.T, theirs.null_space @ theirs.null_space.T) <= 1e-12
    assert ours.success == theirs.success
    if theirs.success:
        assert relative_difference(ours.dx, theirs.dx) <= 1e-12


@pytest.mark.parametrize("example", ARMS)
def test_batched_finite_differences_reproduce_the_reference_loop_on_the_arms(example):
    check_batched_against_reference(paper_problem(bundled_spec(example)))


def test_batched_finite_differences_reproduce_the_reference_loop_with_contacts_base_and_cycle():
    """Contact forces (zero in swing), the floating base and the cyclic rows, on a small biped."""
    check_batched_against_reference(paper_problem(comorph.parse_spec(small_biped_spec())))


@pytest.mark.slow
def test_batched_finite_differences_reproduce_the_reference_loop_on_the_servo_quadruped():
    """The bundled legged example (the reference loop takes about a minute here)."""
    check_batched_against_reference(paper_problem(bundled_spec("quadruped_servo", "paper.yaml")))


def test_batched_finite_differences_honour_unequal_steps():
    """With a gradient step unlike the Hessian step, the pairs (j, k) and (k, j) are different
    points: each is evaluated, and the result still matches the reference loop."""
    problem = paper_problem(bundled_spec("fourbar_arm"))
    x0 = problem.initial_guess()
    options = PaperOptions(gradient_step=2e-6)
    batched = PaperPipeline(problem, options).gradient_jacobians(x0)
    reference = PaperPipeline(problem, PaperOptions(gradient_step=2e-6, evaluation="reference")).gradient_jacobians(x0)
    assert max(relative_difference(a, b) for a, b in zip(batched, reference)) <= 1e-12
