# Tetrabot walking (Ha et al. 2018, section 5.5, Table 7), in continuous time: the walk of
# walking.yaml (the paper's transcription, the motion at its frames only) on the Hermite curve with
# 5 collocation points per interval, a quarter of the cycle on four feet, and 17 frames, so every
# lift-off and touch-down falls on a frame (README, "Motion in continuous time").
# A spherical body, 7 cm radius, and four legs along the directions of a regular tetrahedron:
# front/back at (+-1, 0, -1/sqrt 2), left/right at (0, +-1, 1/sqrt 2). Each leg has a yaw servo
# (axis along the leg) and three pitch servos (hip, knee, ankle): 16 Dynamixel XM430-W350, 4.5 N m
# stall torque. Thigh, shin and foot start at 6, 12.5 and 19 cm; the front and back legs share
# three lengths and the left and right legs three others (six design parameters). Masses, frames and limits: README.md.
name: tetrabot_walking_continuous
gravity: [0.0, 0.0, -9.81]
# The 7 cm spherical body (0.7 kg) as a 10.84 cm cube: same mass, same inertia (2/5 m r^2 = m a^2 / 6).
base: {name: body, type: floating, length: 0.1084, width: 0.1084, height: 0.1084, mass: 0.7}

parameters:
  fb_thigh: {value: 0.06, lower: 0.03, upper: 0.12}
  fb_shin: {value: 0.125, lower: 0.05, upper: 0.2}
  fb_foot: {value: 0.19, lower: 0.08, upper: 0.25}
  lr_thigh: {value: 0.06, lower: 0.03, upper: 0.12}
  lr_shin: {value: 0.125, lower: 0.05, upper: 0.2}
  lr_foot: {value: 0.19, lower: 0.08, upper: 0.25}

# Per leg: a 3 cm bracket turned by the yaw servo (inside the body, 4 cm from its centre, axis along
# the leg), then thigh, shin and foot on pitch joints (axis y of the leg frame), the hip at the body's
# surface. 2 x 2 cm printed links (VeroWhite, 1180 kg/m^3). Each leg frame is the front leg's turned by
# a half-turn of the tetrahedron, so equal joint angles give congruent legs; a positive pitch turns a
# leg away from the leg that shares its bending plane at zero yaw (front-back, left-right).
links:
  - {name: front_bracket, parent: body, length: 0.03, width: 0.02, height: 0.02, density: 1180.0,
     joint: {name: front_yaw, axis: [1, 0, 0], anchor: start, offset: [0.0326598632, 0, -0.0230940108], rpy_deg: [180, 35.2643897, 0], lower_deg: -120, upper_deg: 120}}
  - {name: front_thigh, parent: front_bracket, length: fb_thigh, width: 0.02, height: 0.02, density: 1180.0,
     joint: {name: front_hip, axis: [0, 1, 0], lower_deg: -40, upper_deg: 65}}
  - {name: front_shin, parent: front_thigh, length: fb_shin, width: 0.02, height: 0.02, density: 1180.0,
     joint: {name: front_knee, axis: [0, 1, 0], lower_deg: 20, upper_deg: 140}}
  - {name: front_foot, parent: front_shin, length: fb_foot, width: 0.02, height: 0.02, density: 1180.0,
     joint: {name: front_ankle, axis: [0, 1, 0], lower_deg: -175, upper_deg: -45}}
  - {name: back_bracket, parent: body, length: 0.03, width: 0.02, height: 0.02, density: 1180.0,
     joint: {name: back_yaw, axis: [1, 0, 0], anchor: start, offset: [-0.0326598632, 0, -0.0230940108], rpy_deg: [180, 35.2643897, 180], lower_deg: -120, upper_deg: 120}}
  - {name: back_thigh, parent: back_bracket, length: fb_thigh, width: 0.02, height: 0.02, density: 1180.0,
     joint: {name: back_hip, axis: [0, 1, 0], lower_deg: -40, upper_deg: 65}}
  - {name: back_shin, parent: back_thigh, length: fb_shin, width: 0.02, height: 0.02, density: 1180.0,
     joint: {name: back_knee, axis: [0, 1, 0], lower_deg: 20, upper_deg: 140}}
  - {name: back_foot, parent: back_shin, length: fb_foot, width: 0.02, height: 0.02, density: 1180.0,
     joint: {name: back_ankle, axis: [0, 1, 0], lower_deg: -175, upper_deg: -45}}
  - {name: left_bracket, parent: body, length: 0.03, width: 0.02, height: 0.02, density: 1180.0,
     joint: {name: left_yaw, axis: [1, 0, 0], anchor: start, offset: [0, 0.0326598632, 0.0230940108], rpy_deg: [0, -35.2643897, 90], lower_deg: -120, upper_deg: 120}}
  - {name: left_thigh, parent: left_bracket, length: lr_thigh, width: 0.02, height: 0.02, density: 1180.0,
     joint: {name: left_hip, axis: [0, 1, 0], lower_deg: -60, upper_deg: 45}}
  - {name: left_shin, parent: left_thigh, length: lr_shin, width: 0.02, height: 0.02, density: 1180.0,
     joint: {name: left_knee, axis: [0, 1, 0], lower_deg: -50, upper_deg: 70}}
  - {name: left_foot, parent: left_shin, length: lr_foot, width: 0.02, height: 0.02, density: 1180.0,
     joint: {name: left_ankle, axis: [0, 1, 0], lower_deg: 30, upper_deg: 160}}
  - {name: right_bracket, parent: body, length: 0.03, width: 0.02, height: 0.02, density: 1180.0,
     joint: {name: right_yaw, axis: [1, 0, 0], anchor: start, offset: [0, -0.0326598632, 0.0230940108], rpy_deg: [0, -35.2643897, -90], lower_deg: -120, upper_deg: 120}}
  - {name: right_thigh, parent: right_bracket, length: lr_thigh, width: 0.02, height: 0.02, density: 1180.0,
     joint: {name: right_hip, axis: [0, 1, 0], lower_deg: -60, upper_deg: 45}}
  - {name: right_shin, parent: right_thigh, length: lr_shin, width: 0.02, height: 0.02, density: 1180.0,
     joint: {name: right_knee, axis: [0, 1, 0], lower_deg: -50, upper_deg: 70}}
  - {name: right_foot, parent: right_shin, length: lr_foot, width: 0.02, height: 0.02, density: 1180.0,
     joint: {name: right_ankle, axis: [0, 1, 0], lower_deg: 30, upper_deg: 160}}

payloads:  # Dynamixel XM430-W350 servos, 82 g each, at their joints
  - {name: front_yaw_servo, link: body, anchor: start, offset: [0.0326598632, 0, -0.0230940108], mass: 0.082}
  - {name: front_hip_servo, link: front_bracket, anchor: end, mass: 0.082}
  - {name: front_knee_servo, link: front_thigh, anchor: end, mass: 0.082}
  - {name: front_ankle_servo, link: front_shin, anchor: end, mass: 0.082}
  - {name: back_yaw_servo, link: body, anchor: start, offset: [-0.0326598632, 0, -0.0230940108], mass: 0.082}
  - {name: back_hip_servo, link: back_bracket, anchor: end, mass: 0.082}
  - {name: back_knee_servo, link: back_thigh, anchor: end, mass: 0.082}
  - {name: back_ankle_servo, link: back_shin, anchor: end, mass: 0.082}
  - {name: left_yaw_servo, link: body, anchor: start, offset: [0, 0.0326598632, 0.0230940108], mass: 0.082}
  - {name: left_hip_servo, link: left_bracket, anchor: end, mass: 0.082}
  - {name: left_knee_servo, link: left_thigh, anchor: end, mass: 0.082}
  - {name: left_ankle_servo, link: left_shin, anchor: end, mass: 0.082}
  - {name: right_yaw_servo, link: body, anchor: start, offset: [0, -0.0326598632, 0.0230940108], mass: 0.082}
  - {name: right_hip_servo, link: right_bracket, anchor: end, mass: 0.082}
  - {name: right_knee_servo, link: right_thigh, anchor: end, mass: 0.082}
  - {name: right_ankle_servo, link: right_shin, anchor: end, mass: 0.082}

end_effectors:
  - {name: front_toe, link: front_foot, anchor: end}
  - {name: back_toe, link: back_foot, anchor: end}
  - {name: left_toe, link: left_foot, anchor: end}
  - {name: right_toe, link: right_foot, anchor: end}

# Dynamixel XM430-W350 servos, as on the paper's prototype: 4.5 N m stall torque at 14.0 V (the
# paper); no-load speed 54 rpm = 324 deg/s, between the datasheet's 46 rpm at 12 V and 57 rpm at 14.8 V.
actuators:
  - {type: rotary, name: front_yaw_servo, joint: front_yaw, stall_torque: 4.5, no_load_speed_deg_s: 324}
  - {type: rotary, name: front_hip_servo, joint: front_hip, stall_torque: 4.5, no_load_speed_deg_s: 324}
  - {type: rotary, name: front_knee_servo, joint: front_knee, stall_torque: 4.5, no_load_speed_deg_s: 324}
  - {type: rotary, name: front_ankle_servo, joint: front_ankle, stall_torque: 4.5, no_load_speed_deg_s: 324}
  - {type: rotary, name: back_yaw_servo, joint: back_yaw, stall_torque: 4.5, no_load_speed_deg_s: 324}
  - {type: rotary, name: back_hip_servo, joint: back_hip, stall_torque: 4.5, no_load_speed_deg_s: 324}
  - {type: rotary, name: back_knee_servo, joint: back_knee, stall_torque: 4.5, no_load_speed_deg_s: 324}
  - {type: rotary, name: back_ankle_servo, joint: back_ankle, stall_torque: 4.5, no_load_speed_deg_s: 324}
  - {type: rotary, name: left_yaw_servo, joint: left_yaw, stall_torque: 4.5, no_load_speed_deg_s: 324}
  - {type: rotary, name: left_hip_servo, joint: left_hip, stall_torque: 4.5, no_load_speed_deg_s: 324}
  - {type: rotary, name: left_knee_servo, joint: left_knee, stall_torque: 4.5, no_load_speed_deg_s: 324}
  - {type: rotary, name: left_ankle_servo, joint: left_ankle, stall_torque: 4.5, no_load_speed_deg_s: 324}
  - {type: rotary, name: right_yaw_servo, joint: right_yaw, stall_torque: 4.5, no_load_speed_deg_s: 324}
  - {type: rotary, name: right_hip_servo, joint: right_hip, stall_torque: 4.5, no_load_speed_deg_s: 324}
  - {type: rotary, name: right_knee_servo, joint: right_knee, stall_torque: 4.5, no_load_speed_deg_s: 324}
  - {type: rotary, name: right_ankle_servo, joint: right_ankle, stall_torque: 4.5, no_load_speed_deg_s: 324}

actuator_groups:
  front: [front_yaw_servo, front_hip_servo, front_knee_servo, front_ankle_servo]
  back: [back_yaw_servo, back_hip_servo, back_knee_servo, back_ankle_servo]
  left: [left_yaw_servo, left_hip_servo, left_knee_servo, left_ankle_servo]
  right: [right_yaw_servo, right_hip_servo, right_knee_servo, right_ankle_servo]

# One cycle of a walk in 17 frames over 4 s: the back, right, left and front feet swing in turn
# (8 cm step, 4 cm clearance), with all four feet down between swings, while the others carry the body, which stays level with the
# front/back legs pointing down and the left/right legs up (zero body rotation in this frame).
# comorph moves the body horizontally so the centre of mass stays 1.5 cm inside the support
# polygon (forward while the back foot swings, to the left while the right foot swings, ...).
task:
  transcription: hermite
  collocation: 5
  frames: 17
  duration: 4.0
  cyclic: true
  friction_coefficient: 0.8
  initial_pose_deg: [0, -17, 121, -111, 0, -17, 121, -111, -3, 29, -14, 105, -3, 29, -14, 105]
  plan_scale: {lower: [1.0, 1.0, 1.0], upper: [1.1, 1.1, 1.0]}
  gait:
    type: walk
    step_length: 0.08
    swing_height: 0.04
    base_height: 0.10
    order: [back_toe, right_toe, left_toe, front_toe]
    footholds: {front_toe: [0.25, 0.0], back_toe: [-0.25, 0.0], left_toe: [0.0, 0.25], right_toe: [0.0, -0.25]}
    com_margin: 0.015
    four_foot_support: 0.25  # 4 of the 16 intervals: the feet change on frames only
