"""`comorph new NAME`: write NAME.yaml, a commented starting spec that runs as it is (a planar
two-link arm with two servos carrying a payload), to edit into one's own robot."""

from __future__ import annotations

import re
from pathlib import Path

import typer

from comorph.cli.common import console, fail
from comorph.errors import ComorphError
from comorph.spec import load_spec

# Every field the template sets is explained where it is set; README "Writing a spec" has the rest.
TEMPLATE = """\
# {name}: a starting spec written by `comorph new` (comorph {version}). It runs as it is:
#   comorph optimize {file}
# Edit it into your robot: README "Writing a spec" lists every field, and
# `comorph examples` lists bundled robots to copy from (linear actuators, four-bars, legs).
# Units are SI (m, kg, s, N, N m); angles only in fields ending in _deg.
name: {name}
gravity: [0.0, 0.0, -9.81]
base: {{name: base, type: fixed}}     # or type: floating (a legged robot; see the quadruped examples)

# Design parameters: what co-design may change, each within [lower, upper]. Use a name in place of
# any number below (a length, an attachment coordinate) to make that number designable.
parameters:
  upper_arm_length: {{value: 0.25, lower: 0.15, upper: 0.35}}
  forearm_length: {{value: 0.25, lower: 0.15, upper: 0.35}}

# A kinematic tree of boxes along their local x axis, each on a revolute joint at its parent's
# start or end. This arm moves in the x-z plane: its joints turn about -y, so a positive angle lifts.
links:
  - name: upper_arm
    parent: base
    joint: {{name: shoulder, axis: [0, -1, 0], anchor: start, lower_deg: -30, upper_deg: 210, velocity_limit_deg_s: 180}}
    length: upper_arm_length
    width: 0.04                  # m, along the link's y
    height: 0.04                 # m, along its z
    density: 1000.0              # kg/m^3: mass and inertia from the box
  - name: forearm
    parent: upper_arm
    joint: {{name: elbow, axis: [0, -1, 0], anchor: end, lower_deg: -170, upper_deg: 170, velocity_limit_deg_s: 180}}
    length: forearm_length
    width: 0.04
    height: 0.04
    density: 1000.0

payloads:                        # point masses carried by a link
  - {{name: object, link: forearm, anchor: end, mass: 1.0}}

end_effectors:                   # points the task moves
  - {{name: hand, link: forearm, anchor: end}}

# One servo per joint (type: rotary). Ratings are optional; absent, no limit is checked. Linear
# actuators (type: linear) and four-bar linkages (type: fourbar): see `comorph examples`.
actuators:
  - {{type: rotary, name: shoulder_servo, joint: shoulder, stall_torque: 12.9, no_load_speed_deg_s: 222}}
  - {{type: rotary, name: elbow_servo, joint: elbow, stall_torque: 12.9, no_load_speed_deg_s: 222}}

# What co-design lowers: the peak (as here), rms (the servo torques over the motion), work (their
# positive mechanical work), mass, or weighted (with weights: {{peak: 1.0, mass: 10.0}}); bounds, e.g.
# {{mass: 1.6}} (N m, J, kg), keep others below a value at every step. --objective overrides the kind.
objective: {{kind: peak, bounds: {{}}}}

# The task: where the end effector must be at each of `frames` instants over `duration` seconds
# (here a 30 cm level move in 3 s). comorph finds the joint motion and the servo torques, then lowers
# the peak torque by changing the motion and the design together. As written, the peak is the
# shoulder holding the object at the far end, which no link length changes much: co-design lowers
# it by about 2 %. A faster motion, or a linear actuator's moment arm, gives the design more to do.
task:
  frames: 7
  duration: 3.0
  initial_pose_deg: [70, -110]   # a first guess of the joint angles at frame 0 (elbow up)
  targets:
    hand:
      - [0.10, 0.0, 0.15]
      - [0.15, 0.0, 0.15]
      - [0.20, 0.0, 0.15]
      - [0.25, 0.0, 0.15]
      - [0.30, 0.0, 0.15]
      - [0.35, 0.0, 0.15]
      - [0.40, 0.0, 0.15]
"""

NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")


def spec_path_for(name: str) -> Path:
    """NAME, NAME.yaml or a path to one: the file to write."""
    path = Path(name)
    return path if path.suffix in (".yaml", ".yml") else path.with_name(path.name + ".yaml")


def register(app: typer.Typer) -> None:
    @app.command("new")
    def new_command(
        name: str = typer.Argument(..., metavar="NAME", help="The robot's name; writes NAME.yaml (a path such as robots/arm works too)."),
        force: bool = typer.Option(False, "--force", help="Overwrite NAME.yaml if it exists."),
    ) -> None:
        """Write NAME.yaml: a commented starting spec (a two-link servo arm) that runs as it is."""
        from comorph.version import __version__

        path = spec_path_for(name)
        stem = path.stem
        if not NAME_PATTERN.fullmatch(stem):
            fail(f"NAME: {stem[:40]!r} is not a usable robot name; use letters, digits, '_', '-' or '.', starting with a letter or digit (e.g. comorph new my_arm)")
        if path.exists() and not force:
            fail(f"NAME: {path} exists; give another name or add --force")
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(TEMPLATE.format(name=stem, file=path, version=__version__), encoding="utf-8")
            load_spec(path)  # the template must be a valid spec (a test runs it too)
        except OSError as error:
            fail(f"NAME: cannot write {path} ({error.strerror}); give a writable place")
        except ComorphError as error:  # pragma: no cover - the template is tested
            fail(f"the template is broken ({error}); please report this")
        console.print(f"wrote {path}: a two-link servo arm to edit into your robot", highlight=False)
        console.print(f"run it: comorph optimize {path}", highlight=False)
