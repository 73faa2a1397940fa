# Overlay for ur5_robot.urdf (example-robot-data 6.0.0, BSD-3-Clause, see LICENSE): what the URDF
# cannot say. `comorph import-urdf ur5_robot.urdf overlay.yaml --out ur5.yaml` writes the spec.
# Offsets below are in the URDF's link frames.
name: ur5_payload

# Design parameters: the upper arm (shoulder to elbow, URDF 0.425 m) and the forearm (elbow to
# wrist 1, URDF 0.39225 m), each within +-20 % of the URDF's length.
design:
  upper_arm_length: {joint: elbow_joint, axis: z, lower: 0.34, upper: 0.51}
  forearm_length: {joint: wrist_1_joint, axis: z, lower: 0.3138, upper: 0.4707}

# The upper arm's and forearm's mass and inertia stretch with their lengths, like boxes.
inertia_scaling: box

# Actuators: the URDF's six <transmission> give a rotary servo per joint, each with the joint's
# <limit effort> as its torque_limit (150 N m on the shoulder and elbow, 28 N m on the wrists);
# the joints keep the URDF's <limit velocity> (3.15 and 3.2 rad/s) as velocity_limit_deg_s.

# A 3 kg object held 5 cm out of the flange, on the tool axis.
payloads:
  - {name: object, link: tool0, offset: [0.0, 0.0, 0.05], mass: 3.0}
end_effectors:
  - {name: tool, link: tool0, offset: [0.0, 0.0, 0.05]}

# The task: pick the object up low on the right and place it high on the left, 2 s, at rest at
# both ends (the targets are the tool point of a joint path eased by a half cosine).
task:
  frames: 9
  duration: 2.0
  initial_pose_deg: [-60, -45, 90, -135, -90, 0]
  targets:
    tool:
      - [0.4308, -0.5279, -0.0200]
      - [0.4724, -0.4933, -0.0002]
      - [0.5723, -0.3752, 0.0566]
      - [0.6572, -0.1599, 0.1417]
      - [0.6426, 0.1091, 0.2403]
      - [0.5110, 0.3351, 0.3341]
      - [0.3353, 0.4543, 0.4079]
      - [0.2033, 0.4874, 0.4533]
      - [0.1567, 0.4897, 0.4684]
