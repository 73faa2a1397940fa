# Overlay for arm.urdf: what a URDF cannot say. `comorph import-urdf arm.urdf overlay.yaml
# --out arm_spec.yaml` writes a comorph spec; positions below are in the URDF link frames.
name: urdf_arm

# Design parameters are lengths: the magnitude of one component of a joint's origin (the URDF's
# sign is kept). One name on a list of joints would tie them (left-right symmetry).
design:
  upper_length: {joint: elbow, axis: z, lower: 0.20, upper: 0.50}   # shoulder to elbow (URDF: 0.35)
  fore_length: {joint: wrist, axis: z, lower: 0.15, upper: 0.45}    # elbow to wrist (URDF: 0.30)

# How the upper arm's and forearm's inertias follow their lengths: stretched like a box
# (mass and centre of mass grow with the length). `kept` leaves the URDF's values.
inertia_scaling: box

# Actuators: the URDF has no <transmission>, so by default every revolute joint gets a rotary
# servo (`rotary: all`); `rotary: [names]` or `none` and `actuators:` (linear actuators, as in a
# spec, attachment points in URDF link frames) change that.

payloads:
  - {name: object, link: tool0, offset: [0.0, 0.0, 0.03], mass: 2.0}
end_effectors:
  - {name: tool, link: tool0, offset: [0.0, 0.0, 0.03]}

# The task, as in a spec: carry the 2 kg object along a rising arc in front of the arm.
task:
  frames: 9
  duration: 2.0
  initial_pose_deg: [-40, 40, 60, -50]
  targets:
    tool:
      - [0.4963, -0.4164, 0.4216]
      - [0.5759, -0.3325, 0.3934]
      - [0.6378, -0.2321, 0.3710]
      - [0.6777, -0.1195, 0.3608]
      - [0.6928, 0.0, 0.3673]
      - [0.6811, 0.1201, 0.3922]
      - [0.6421, 0.2337, 0.4341]
      - [0.5772, 0.3333, 0.4882]
      - [0.4914, 0.4123, 0.5475]
