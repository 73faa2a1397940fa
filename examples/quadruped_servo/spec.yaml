# Small quadruped with rotary servos (Ha et al. 2018, section 5.4).
# A 20 cm body carrying four 500 g weights; each front leg has a hip-roll, hip and knee servo
# (thigh 8 cm, shin 16 cm), each rear leg a hip-roll, hip, knee and ankle servo (thigh, shin
# and foot 8 cm each): 14 servos (the paper's Table 1), 3.7 N m stall torque. Left and right
# legs share their lengths (five design parameters). The task is one cycle of a statically
# stable walk in 4 s, one foot in swing at a time, in 13 frames; paper.yaml is the paper's 2 s one.
name: quadruped_servo
gravity: [0.0, 0.0, -9.81]
base: {name: body, type: floating, length: 0.20, width: 0.10, height: 0.05, mass: 0.6}

parameters:
  front_thigh: {value: 0.08, lower: 0.04, upper: 0.14}
  front_shin: {value: 0.16, lower: 0.08, upper: 0.22}
  rear_thigh: {value: 0.08, lower: 0.04, upper: 0.14}
  rear_shin: {value: 0.08, lower: 0.04, upper: 0.14}
  rear_foot: {value: 0.08, lower: 0.04, upper: 0.14}

links:
  - name: lf_hip
    parent: body
    joint: {name: lf_hip_roll, axis: [1, 0, 0], anchor: start, offset: [0.08, 0.05, 0.0], lower_deg: -45, upper_deg: 45}
    length: 0.02
    width: 0.03
    height: 0.03
    density: 1200.0
  - name: lf_thigh
    parent: lf_hip
    joint: {name: lf_hip, axis: [0, -1, 0], anchor: end, lower_deg: -170, upper_deg: 170}
    length: front_thigh
    width: 0.03
    height: 0.03
    density: 1200.0
  - name: lf_shin
    parent: lf_thigh
    joint: {name: lf_knee, axis: [0, -1, 0], anchor: end, lower_deg: -170, upper_deg: 170}
    length: front_shin
    width: 0.03
    height: 0.03
    density: 1200.0
  - name: rf_hip
    parent: body
    joint: {name: rf_hip_roll, axis: [1, 0, 0], anchor: start, offset: [0.08, -0.05, 0.0], lower_deg: -45, upper_deg: 45}
    length: 0.02
    width: 0.03
    height: 0.03
    density: 1200.0
  - name: rf_thigh
    parent: rf_hip
    joint: {name: rf_hip, axis: [0, -1, 0], anchor: end, lower_deg: -170, upper_deg: 170}
    length: front_thigh
    width: 0.03
    height: 0.03
    density: 1200.0
  - name: rf_shin
    parent: rf_thigh
    joint: {name: rf_knee, axis: [0, -1, 0], anchor: end, lower_deg: -170, upper_deg: 170}
    length: front_shin
    width: 0.03
    height: 0.03
    density: 1200.0
  - name: lh_hip
    parent: body
    joint: {name: lh_hip_roll, axis: [1, 0, 0], anchor: start, offset: [-0.12, 0.05, 0.0], lower_deg: -45, upper_deg: 45}
    length: 0.02
    width: 0.03
    height: 0.03
    density: 1200.0
  - name: lh_thigh
    parent: lh_hip
    joint: {name: lh_hip, axis: [0, -1, 0], anchor: end, lower_deg: -170, upper_deg: 170}
    length: rear_thigh
    width: 0.03
    height: 0.03
    density: 1200.0
  - name: lh_shin
    parent: lh_thigh
    joint: {name: lh_knee, axis: [0, -1, 0], anchor: end, lower_deg: -170, upper_deg: 170}
    length: rear_shin
    width: 0.03
    height: 0.03
    density: 1200.0
  - name: lh_foot
    parent: lh_shin
    joint: {name: lh_ankle, axis: [0, -1, 0], anchor: end, lower_deg: -170, upper_deg: 170}
    length: rear_foot
    width: 0.03
    height: 0.03
    density: 1200.0
  - name: rh_hip
    parent: body
    joint: {name: rh_hip_roll, axis: [1, 0, 0], anchor: start, offset: [-0.12, -0.05, 0.0], lower_deg: -45, upper_deg: 45}
    length: 0.02
    width: 0.03
    height: 0.03
    density: 1200.0
  - name: rh_thigh
    parent: rh_hip
    joint: {name: rh_hip, axis: [0, -1, 0], anchor: end, lower_deg: -170, upper_deg: 170}
    length: rear_thigh
    width: 0.03
    height: 0.03
    density: 1200.0
  - name: rh_shin
    parent: rh_thigh
    joint: {name: rh_knee, axis: [0, -1, 0], anchor: end, lower_deg: -170, upper_deg: 170}
    length: rear_shin
    width: 0.03
    height: 0.03
    density: 1200.0
  - name: rh_foot
    parent: rh_shin
    joint: {name: rh_ankle, axis: [0, -1, 0], anchor: end, lower_deg: -170, upper_deg: 170}
    length: rear_foot
    width: 0.03
    height: 0.03
    density: 1200.0

payloads:
  - {name: weight_lf, link: body, anchor: start, offset: [0.06, 0.03, 0.03], mass: 0.5}
  - {name: weight_rf, link: body, anchor: start, offset: [0.06, -0.03, 0.03], mass: 0.5}
  - {name: weight_lh, link: body, anchor: start, offset: [-0.06, 0.03, 0.03], mass: 0.5}
  - {name: weight_rh, link: body, anchor: start, offset: [-0.06, -0.03, 0.03], mass: 0.5}

end_effectors:
  - {name: lf_foot, link: lf_shin, anchor: end}
  - {name: rf_foot, link: rf_shin, anchor: end}
  - {name: lh_foot, link: lh_foot, anchor: end}
  - {name: rh_foot, link: rh_foot, anchor: end}

# Dynamixel XM430-W210 servos, as on the paper's prototype: 3.7 N m stall torque (the paper; the
# ROBOTIS datasheet gives it at 14.8 V) and, at that voltage, 95 rpm = 570 deg/s with no load.
actuators:
  - {type: rotary, name: lf_hip_roll_servo, joint: lf_hip_roll, stall_torque: 3.7, no_load_speed_deg_s: 570}
  - {type: rotary, name: lf_hip_servo, joint: lf_hip, stall_torque: 3.7, no_load_speed_deg_s: 570}
  - {type: rotary, name: lf_knee_servo, joint: lf_knee, stall_torque: 3.7, no_load_speed_deg_s: 570}
  - {type: rotary, name: rf_hip_roll_servo, joint: rf_hip_roll, stall_torque: 3.7, no_load_speed_deg_s: 570}
  - {type: rotary, name: rf_hip_servo, joint: rf_hip, stall_torque: 3.7, no_load_speed_deg_s: 570}
  - {type: rotary, name: rf_knee_servo, joint: rf_knee, stall_torque: 3.7, no_load_speed_deg_s: 570}
  - {type: rotary, name: lh_hip_roll_servo, joint: lh_hip_roll, stall_torque: 3.7, no_load_speed_deg_s: 570}
  - {type: rotary, name: lh_hip_servo, joint: lh_hip, stall_torque: 3.7, no_load_speed_deg_s: 570}
  - {type: rotary, name: lh_knee_servo, joint: lh_knee, stall_torque: 3.7, no_load_speed_deg_s: 570}
  - {type: rotary, name: lh_ankle_servo, joint: lh_ankle, stall_torque: 3.7, no_load_speed_deg_s: 570}
  - {type: rotary, name: rh_hip_roll_servo, joint: rh_hip_roll, stall_torque: 3.7, no_load_speed_deg_s: 570}
  - {type: rotary, name: rh_hip_servo, joint: rh_hip, stall_torque: 3.7, no_load_speed_deg_s: 570}
  - {type: rotary, name: rh_knee_servo, joint: rh_knee, stall_torque: 3.7, no_load_speed_deg_s: 570}
  - {type: rotary, name: rh_ankle_servo, joint: rh_ankle, stall_torque: 3.7, no_load_speed_deg_s: 570}

actuator_groups:
  front: [lf_hip_roll_servo, lf_hip_servo, lf_knee_servo, rf_hip_roll_servo, rf_hip_servo, rf_knee_servo]
  rear: [lh_hip_roll_servo, lh_hip_servo, lh_knee_servo, lh_ankle_servo, rh_hip_roll_servo, rh_hip_servo, rh_knee_servo, rh_ankle_servo]

task:
  # Continuous time (the default hermite transcription). The paper's 2 s walk (paper.yaml) hands
  # one foot's support to the next at a single frame, which the continuous curve cannot balance;
  # this walk takes 4 s, holds all four feet down for a third of each foot's slot, keeps the
  # zero-moment point 1 cm inside the support, and checks the physics at 5 points inside every
  # interval (at 3 a stance foot drifted 2.2 mm off the ground between them).
  frames: 13
  duration: 4.0
  collocation: 5
  cyclic: true
  friction_coefficient: 0.8
  initial_pose_deg: [0, -60, -60, 0, -60, -60, 0, -60, -60, 60, 0, -60, -60, 60]
  gait:
    type: walk
    step_length: 0.06
    swing_height: 0.03
    base_height: 0.20
    sway: 0.015
    order: [lh_foot, lf_foot, rh_foot, rf_foot]
    footholds: {lf_foot: [0.10, 0.05], rf_foot: [0.10, -0.05], lh_foot: [-0.10, 0.05], rh_foot: [-0.10, -0.05]}
    four_foot_support: 0.333333
    com_margin: 0.01
