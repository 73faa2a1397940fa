import os

# One BLAS thread: the suite runs on 2-core machines, where a second BLAS thread per process only
# adds contention (a 200 x 73 SVD took 0.07-0.8 s instead of 1.5 ms under load). Set before numpy loads.
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

from pathlib import Path  # noqa: E402 (after the BLAS setting)

import pytest  # noqa: E402

import comorph  # noqa: E402
from comorph.examples import bundled_spec  # noqa: E402
from comorph.spec import Transcription  # noqa: E402

SPECS = Path(__file__).parent / "specs"
MANIPULATOR = bundled_spec("manipulator_linear")
SPATIAL_ARM = SPECS / "spatial_arm.yaml"
MIXED_ARM = SPECS / "mixed_arm.yaml"  # four-bar, linear and rotary actuators on one arm
PRISMATIC_ARM = SPECS / "prismatic_arm.yaml"  # revolute and prismatic joints, motors along the prismatic ones
FOURBAR_ARM = bundled_spec("fourbar_arm")


QUADRUPED_SERVO = bundled_spec("quadruped_servo", "paper.yaml")  # floating base, contacts, cyclic walk (the paper's task, frames)
FIXED_BASE = [MANIPULATOR, SPATIAL_ARM, MIXED_ARM, FOURBAR_ARM, PRISMATIC_ARM]
FIXED_BASE_IDS = ["manipulator", "spatial_arm", "mixed_arm", "fourbar_arm", "prismatic_arm"]


@pytest.fixture(scope="session", params=FIXED_BASE, ids=FIXED_BASE_IDS)
def problem(request):
    return comorph.problem_from_spec(comorph.load_spec(request.param))


@pytest.fixture(scope="session", params=FIXED_BASE + [QUADRUPED_SERVO], ids=FIXED_BASE_IDS + ["quadruped_servo"])
def any_problem(request):
    """Every kind of problem, legged included (for checks that do not need a Pinocchio twin)."""
    return comorph.problem_from_spec(comorph.load_spec(request.param))


@pytest.fixture(scope="session")
def manipulator():
    return comorph.problem_from_spec(comorph.load_spec(MANIPULATOR))


@pytest.fixture(scope="session")
def manipulator_x0(manipulator):
    return manipulator.initial_guess()


TRANSCRIPTIONS = ["frames", "hermite"]  # comorph.spec.Transcription values, for parametrised tests


def in_transcription(spec, transcription: str, **task):
    """A spec (a Spec, or a path to one) with its task's transcription set (and any other task fields)."""
    spec = comorph.load_spec(spec) if isinstance(spec, (str, Path)) else spec
    task = spec.task.model_copy(update={"transcription": Transcription(transcription), **task})
    return spec.model_copy(update={"task": task})


def problem_in(spec, transcription: str, **task):
    """The problem of a spec (a Spec, or a path to one) in the given transcription."""
    return comorph.problem_from_spec(in_transcription(spec, transcription, **task))


def random_design(robot, rng):
    """A design strictly inside the bounds."""
    lo, hi = robot.design_lower, robot.design_upper
    return lo + (hi - lo) * rng.uniform(0.2, 0.8, size=robot.np)


def perturbed_point(problem, rng, scale=0.05):
    """A generic x (off the manifold) to check derivatives away from special points."""
    x = problem.initial_guess()
    layout = problem.layout
    # Near the spec's design (a few % of each range), where every four-bar still closes.
    robot = problem.robot
    x[layout.design_index] += (robot.design_upper - robot.design_lower) * rng.uniform(-0.03, 0.03, size=robot.np)
    x[layout.q_index] += rng.normal(scale=scale, size=layout.q_index.shape)
    x[layout.tau_index] += rng.normal(scale=10.0, size=layout.tau_index.shape)
    stance = layout.contact_force_columns
    x[stance] += rng.normal(scale=5.0, size=stance.shape)
    return x


def examples_quick_first(paths):
    """Bundled specs as pytest params: the manipulator in the quick run, every other example marked
    slow (CI runs them all), so the quick run still covers each check once."""
    return [pytest.param(p, marks=() if p.parent.name == "manipulator_linear" else pytest.mark.slow, id=f"{p.parent.name}/{p.stem}") for p in paths]
