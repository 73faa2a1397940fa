"""comorph: computational co-design of robot design parameters and motion (Ha et al., IJRR 2018).

The pipeline, one package per stage, data flowing one way:

    spec (YAML) -> model/ -> plan/ -> problem/ -> solve/ -> record/ -> export/ -> replay/ -> verify/ -> view/
                   robot     motion   variables,  edit step,  run       URDF,     MuJoCo     dense      plots,
                   design    plan,    residuals,  retraction, record,   MJCF,     replay     dynamics,  report,
                   params    IK init  Jacobians   strategies  tables    CSV                  limits     3-D view

    problem = comorph.problem_from_spec("examples/manipulator_linear/spec.yaml")
    x0 = problem.initial_guess()
    result = comorph.optimize(problem, x0, comorph.OptimizeOptions(iterations=100))
    problem.peak_actuator_force(result.x), problem.design_dict(result.x)

The run API does what the command line does, from a notebook:

    run = comorph.Run.from_spec("examples/manipulator_linear/spec.yaml")
    run.optimize(comorph.OptimizeOptions(iterations=100), directory="runs/manipulator")
    run.peak_actuator_force(), run.design
    run.verify(); run.report(); run.export(); run.simulate(); run.view()
    run = comorph.Run.load("runs/manipulator")

`run.verify()` (and every `comorph optimize`) checks that both points hold in physics and writes
verification.json; comorph.verify has `verify_point`, `verify_run` and `VerifyOptions` (imported on
demand: they load Pinocchio and MuJoCo).

A design study (a base spec and what varies in it; comorph.study): every case a run directory,
run on Dask, and the study table (a list of row dicts, one per case, as study.csv) returned:

    rows = comorph.sweep("examples/manipulator_linear/study.yaml", workers=2)

One edit step by hand (the paper's interactive mode):

    lin = comorph.Linearization.at(problem, x)
    step = comorph.solve_edit_step(problem, lin, comorph.EditRequest(pinned, delta))
    x_next = comorph.retract(problem, x + step.dx)

The design editor in the browser (the paper's interactive mode; `comorph edit` on the command line):

    editor = comorph.edit("examples/manipulator_linear/spec.yaml")  # prints its URL
    editor.session.design(); editor.stop()

This module only re-exports; see comorph.pipeline, comorph.run and comorph.editor.
"""

from comorph.errors import ComorphError, SpecError, SpecWarning, TaskError
from comorph.examples import bundled_spec, bundled_specs
from comorph.model import Robot, build_robot
from comorph.pipeline import problem_from_spec
from comorph.plan import MotionPlan, plan_from_spec
from comorph.problem import CoDesignProblem, VariableLayout
from comorph.problem.multitask import MultiTaskProblem
from comorph.problem.problem import Peak
from comorph.run import Run
from comorph.solve import (
    EditMode,
    EditRequest,
    EditStep,
    ForceStrategy,
    IterationRecord,
    Linearization,
    ObjectiveOptions,
    OptimizeOptions,
    OptimizeResult,
    QPSolver,
    StepWeights,
    StopReason,
    optimize,
    retract,
    solve_edit_step,
)
from comorph.solve.nlp import NLPOptions, NLPResult
from comorph.spec import ObjectiveKind, Spec, Transcription, load_spec, parse_spec, with_objective, with_transcription
from comorph.study import Study, load_study, sweep
from comorph.version import __version__


def edit(source, port: int = 8080, open_browser: bool = False, **options):
    """Serve the design editor on a spec (path or Spec), a run directory or a Run on 127.0.0.1, print
    its URL and return it without blocking (`.url`, `.session`, `.stop()`); see comorph.editor.edit."""
    from comorph.editor import edit as serve_editor  # viser loads only here

    return serve_editor(source, port=port, open_browser=open_browser, **options)


__all__ = [
    "CoDesignProblem",
    "ComorphError",
    "EditMode",
    "EditRequest",
    "EditStep",
    "ForceStrategy",
    "IterationRecord",
    "Linearization",
    "MotionPlan",
    "MultiTaskProblem",
    "NLPOptions",
    "NLPResult",
    "ObjectiveKind",
    "ObjectiveOptions",
    "OptimizeOptions",
    "OptimizeResult",
    "Peak",
    "QPSolver",
    "Robot",
    "Run",
    "Spec",
    "SpecError",
    "Study",
    "SpecWarning",
    "StepWeights",
    "StopReason",
    "TaskError",
    "Transcription",
    "VariableLayout",
    "__version__",
    "build_robot",
    "edit",
    "bundled_spec",
    "bundled_specs",
    "load_spec",
    "load_study",
    "optimize",
    "parse_spec",
    "plan_from_spec",
    "problem_from_spec",
    "retract",
    "solve_edit_step",
    "sweep",
    "with_objective",
    "with_transcription",
]
