"""The time order of the KKT systems (problem/banded_kkt.py): where every variable sits in time,
the same answers as SuperLU's own order, and a fill per row that does not grow with the
collocation points (what makes an iteration linear in them)."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla
import yaml

import comorph
from comorph.examples import bundled_spec
from comorph.model.robot import build_robot
from comorph.plan.from_spec import plan_from_spec
from comorph.problem.banded_kkt import OrderedLU, factorize_kkt, kkt_order, variable_stages
from comorph.problem.problem import CoDesignProblem
from comorph.solve.edit_step import StepWeights, weight_vector

SERVO = yaml.safe_load(bundled_spec("quadruped_servo", "paper.yaml").read_text())


def servo_walk(points: int) -> CoDesignProblem:
    """The servo quadruped's continuous-time walk (README "Legged plans") at `points` per interval."""
    data = copy.deepcopy(SERVO)
    data["task"].update(duration=4.0, transcription="hermite", collocation=points)
    data["task"]["gait"].update(four_foot_support=1 / 3, com_margin=0.01)
    spec = comorph.parse_spec(data, directory=bundled_spec("quadruped_servo", "paper.yaml").parent)
    robot = build_robot(spec)
    return CoDesignProblem(robot, plan_from_spec(spec, robot=robot))


@pytest.fixture(scope="module")
def walks() -> dict[int, CoDesignProblem]:
    return {points: servo_walk(points) for points in (3, 9)}


def retraction_kkt(problem: CoDesignProblem) -> tuple[sp.csc_matrix, sp.csc_matrix, np.ndarray]:
    """The retraction's KKT system at the initial motion (design held): K, A and the weights."""
    x = problem.initial_guess()
    free = problem.layout.motion_index
    w = weight_vector(problem, StepWeights())[free]
    A = problem.equalities.calc_diff(x)[1][:, free].tocsc()
    d = 1e-12 * float((A.power(2) @ (1.0 / w)).max())
    return sp.bmat([[sp.diags(w), A.T], [A, -d * sp.identity(A.shape[0])]], format="csc"), A, w


def test_every_variable_has_its_place_in_time(walks):
    problem = walks[3]
    layout, transcription = problem.layout, problem.transcription
    stages = variable_stages(problem)
    assert np.isinf(stages.frame[layout.design_index]).all() and (stages.node[layout.design_index] == -1).all()
    for index in (layout.q_index, layout.v_index, layout.a_index):
        assert (stages.frame[index] == np.arange(layout.frames)[:, None]).all() and (stages.node[index] == -1).all()
    assert (stages.node[layout.tau_index] == np.arange(layout.nodes)[:, None]).all()
    inside = transcription.frame_of_node < 0  # a node inside interval k is settled with frame k + 1
    assert (stages.frame[layout.tau_index[inside, 0]] == transcription.node_interval[inside] + 1).all()
    feet = layout.contact_force_index
    assert (stages.node[feet[feet >= 0].reshape(-1, 3)[:, 0]] >= 0).all()


def test_a_multi_task_problem_numbers_its_tasks_nodes_and_frames_apart():
    problem = comorph.Run.from_spec(bundled_spec("tetrabot", "both.yaml")).problem
    stages = variable_stages(problem)
    nodes = [np.unique(stages.node[task.layout.tau_index]) for task in problem.task_problems.values()]
    frames = [np.unique(stages.frame[task.layout.q_index]) for task in problem.task_problems.values()]
    assert not np.intersect1d(*nodes).size and not np.intersect1d(*frames).size


def test_the_time_order_gives_superlus_answer_on_a_legged_curve(walks):
    K, A, w = retraction_kkt(walks[3])
    lu = factorize_kkt(K, kkt_order(A, variable_stages(walks[3])[walks[3].layout.motion_index], w), spla.splu)
    assert isinstance(lu, OrderedLU)  # accurate enough on its probe: no fallback
    rng = np.random.default_rng(1)
    rhs = np.concatenate([np.zeros(A.shape[1]), A @ rng.standard_normal(A.shape[1])])  # a consistent right-hand side
    ours, superlu = lu.solve(rhs), spla.splu(K).solve(rhs)
    assert np.abs(ours - superlu)[: A.shape[1]].max() <= 1e-6 * np.abs(superlu[: A.shape[1]]).max()
    assert np.abs(K @ ours - rhs).max() <= 1e-8 * np.abs(rhs).max()


def test_the_fill_per_row_grows_far_slower_than_superlus_own_order(walks):
    ours, superlu = {}, {}
    for points, problem in walks.items():
        K, A, w = retraction_kkt(problem)
        lu = OrderedLU(K, kkt_order(A, variable_stages(problem)[problem.layout.motion_index], w))
        ours[points] = (lu.lu.L.nnz + lu.lu.U.nnz) / K.shape[0]
        default = spla.splu(K)
        superlu[points] = (default.L.nnz + default.U.nnz) / K.shape[0]
    # What still grows here is each interval's stance rows, which all read the same knots: a dense
    # block of their count, which compress_knot_rows removes (the test below); SuperLU's order
    # also fills every node's rows.
    assert ours[9] < 0.6 * superlu[9] and ours[9] / ours[3] < superlu[9] / superlu[3], (ours, superlu)


def test_an_inaccurate_order_falls_back_to_pivoting():
    # A first pivot of 1e-20 in this order: without pivoting the answer is lost, so the fallback answers.
    K = sp.csc_matrix(np.array([[1e-20, 1.0, 0.0], [1.0, 1.0, 1.0], [0.0, 1.0, 3.0]]))
    lu = factorize_kkt(K, np.arange(3), spla.splu)
    assert not isinstance(lu, OrderedLU)
    assert np.allclose(K @ lu.solve(np.array([1.0, 2.0, 3.0])), [1.0, 2.0, 3.0])


def test_knot_rows_compressed_give_the_same_steps_and_a_fill_that_stops_growing(walks):
    """compress_knot_rows: at 18 points per interval a stance interval's rows outnumber the knots
    they read; replaced by an orthonormal basis of each group, the retraction's steps are the same
    (least_norm_solver against SuperLU on the whole system) and the fill per node no longer grows
    with the points (it did by 1.6x from 3 to 24 points: README "Speed")."""
    from comorph.problem.banded_kkt import compress_knot_rows
    from comorph.solve.retraction import least_norm_solver

    fill = {}
    for points, problem in ((3, walks[3]), (18, servo_walk(18))):
        K, A, w = retraction_kkt(problem)
        stages = variable_stages(problem)[problem.layout.motion_index]
        compressed, basis = compress_knot_rows(A, stages)
        assert np.abs(basis @ A - compressed).max() < 1e-12 and abs(compressed.T @ compressed - A.T @ A).max() < 1e-9 * abs(A.T @ A).max()
        d = -K[-1, -1]
        lu = OrderedLU(sp.bmat([[sp.diags(w), compressed.T], [compressed, -d * sp.identity(compressed.shape[0])]], format="csc"), kkt_order(compressed, stages, w))
        fill[points] = (lu.lu.L.nnz + lu.lu.U.nnz) / problem.layout.nodes
        r = A @ np.random.default_rng(2).standard_normal(A.shape[1])  # a consistent right-hand side
        whole = spla.splu(K).solve(np.concatenate([np.zeros(A.shape[1]), -r]))[: A.shape[1]]
        assert np.abs(least_norm_solver(A, w, stages)(r) - whole).max() <= 1e-8 * np.abs(whole).max()
        if points == 18:
            assert compressed.shape[0] < 0.95 * A.shape[0]
    assert fill[18] < 1.1 * fill[3], fill
