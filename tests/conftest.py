from pathlib import Path

import numpy as np
import pytest

import comorph
from comorph.examples import bundled_spec

SPECS = Path(__file__).parent / "specs"
MANIPULATOR = bundled_spec("manipulator_linear")
SPATIAL_ARM = SPECS / "spatial_arm.yaml"


@pytest.fixture(scope="session", params=[MANIPULATOR, SPATIAL_ARM], ids=["manipulator", "spatial_arm"])
def problem(request):
    return comorph.problem_from_spec(comorph.load_spec(request.param))


@pytest.fixture(scope="session")
def manipulator():
    return comorph.problem_from_spec(comorph.load_spec(MANIPULATOR))


@pytest.fixture(scope="session")
def manipulator_x0(manipulator):
    return manipulator.initial_guess()


def random_design(robot, rng):
    """A design strictly inside the bounds."""
    lo, hi = robot.design_lower, robot.design_upper
    return lo + (hi - lo) * rng.uniform(0.2, 0.8, size=robot.np)


def perturbed_point(problem, rng, scale=0.05):
    """A generic x (off the manifold) to check derivatives away from special points."""
    x = problem.initial_guess()
    layout = problem.layout
    x[layout.design_index] = random_design(problem.robot, rng)
    x[layout.q_index] += rng.normal(scale=scale, size=layout.q_index.shape)
    x[layout.tau_index] += rng.normal(scale=10.0, size=layout.tau_index.shape)
    return x
