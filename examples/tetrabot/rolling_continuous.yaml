# Tetrabot rolling (Ha et al. 2018, section 5.5, Table 6; the tumbling gait of Pai et al. 1995), in
# continuous time: the roll of rolling.yaml (the paper's transcription, the motion at its frames
# only) on the Hermite curve with 3 collocation points per interval (README, "Motion in continuous
# time"). Its start misses an ankle's curve hull between frames, so a run first moves it onto every
# constraint (seconds).
# A spherical body, 7 cm radius, and four legs along the directions of a regular tetrahedron:
# front/back at (+-1, 0, -1/sqrt 2), left/right at (0, +-1, 1/sqrt 2). Each leg has a yaw servo
# (axis along the leg) and three pitch servos (hip, knee, ankle): 16 Dynamixel XM430-W350, 4.5 N m
# stall torque. Thigh, shin and foot start at 6, 12.5 and 19 cm; all four legs share them
# (spherical symmetry: three design parameters). Masses, frames and limits: README.md.
name: tetrabot_rolling_continuous
gravity: [0.0, 0.0, -9.81]
# The 7 cm spherical body (0.7 kg) as a 10.84 cm cube: same mass, same inertia (2/5 m r^2 = m a^2 / 6).
base: {name: body, type: floating, length: 0.1084, width: 0.1084, height: 0.1084, mass: 0.7}

parameters:
  thigh: {value: 0.06, lower: 0.03, upper: 0.12}
  shin: {value: 0.125, lower: 0.05, upper: 0.2}
  foot: {value: 0.19, lower: 0.08, upper: 0.25}

# Per leg: a 3 cm bracket turned by the yaw servo (inside the body, 4 cm from its centre, axis along
# the leg), then thigh, shin and foot on pitch joints (axis y of the leg frame), the hip at the body's
# surface. 2 x 2 cm printed links (VeroWhite, 1180 kg/m^3). Each leg frame is the front leg's turned by
# a half-turn of the tetrahedron, so equal joint angles give congruent legs; a positive pitch turns a
# leg away from the leg that shares its bending plane at zero yaw (front-back, left-right).
links:
  - {name: front_bracket, parent: body, length: 0.03, width: 0.02, height: 0.02, density: 1180.0,
     joint: {name: front_yaw, axis: [1, 0, 0], anchor: start, offset: [0.0326598632, 0, -0.0230940108], rpy_deg: [180, 35.2643897, 0], lower_deg: -120, upper_deg: 120}}
  - {name: front_thigh, parent: front_bracket, length: thigh, width: 0.02, height: 0.02, density: 1180.0,
     joint: {name: front_hip, axis: [0, 1, 0], lower_deg: -40, upper_deg: 65}}
  - {name: front_shin, parent: front_thigh, length: shin, width: 0.02, height: 0.02, density: 1180.0,
     joint: {name: front_knee, axis: [0, 1, 0], lower_deg: 20, upper_deg: 140}}
  - {name: front_foot, parent: front_shin, length: foot, width: 0.02, height: 0.02, density: 1180.0,
     joint: {name: front_ankle, axis: [0, 1, 0], lower_deg: -175, upper_deg: -45}}
  - {name: back_bracket, parent: body, length: 0.03, width: 0.02, height: 0.02, density: 1180.0,
     joint: {name: back_yaw, axis: [1, 0, 0], anchor: start, offset: [-0.0326598632, 0, -0.0230940108], rpy_deg: [180, 35.2643897, 180], lower_deg: -120, upper_deg: 120}}
  - {name: back_thigh, parent: back_bracket, length: thigh, width: 0.02, height: 0.02, density: 1180.0,
     joint: {name: back_hip, axis: [0, 1, 0], lower_deg: -40, upper_deg: 65}}
  - {name: back_shin, parent: back_thigh, length: shin, width: 0.02, height: 0.02, density: 1180.0,
     joint: {name: back_knee, axis: [0, 1, 0], lower_deg: 20, upper_deg: 140}}
  - {name: back_foot, parent: back_shin, length: foot, width: 0.02, height: 0.02, density: 1180.0,
     joint: {name: back_ankle, axis: [0, 1, 0], lower_deg: -175, upper_deg: -45}}
  - {name: left_bracket, parent: body, length: 0.03, width: 0.02, height: 0.02, density: 1180.0,
     joint: {name: left_yaw, axis: [1, 0, 0], anchor: start, offset: [0, 0.0326598632, 0.0230940108], rpy_deg: [0, -35.2643897, 90], lower_deg: -120, upper_deg: 120}}
  - {name: left_thigh, parent: left_bracket, length: thigh, width: 0.02, height: 0.02, density: 1180.0,
     joint: {name: left_hip, axis: [0, 1, 0], lower_deg: -60, upper_deg: 45}}
  - {name: left_shin, parent: left_thigh, length: shin, width: 0.02, height: 0.02, density: 1180.0,
     joint: {name: left_knee, axis: [0, 1, 0], lower_deg: -50, upper_deg: 70}}
  - {name: left_foot, parent: left_shin, length: foot, width: 0.02, height: 0.02, density: 1180.0,
     joint: {name: left_ankle, axis: [0, 1, 0], lower_deg: 30, upper_deg: 160}}
  - {name: right_bracket, parent: body, length: 0.03, width: 0.02, height: 0.02, density: 1180.0,
     joint: {name: right_yaw, axis: [1, 0, 0], anchor: start, offset: [0, -0.0326598632, 0.0230940108], rpy_deg: [0, -35.2643897, -90], lower_deg: -120, upper_deg: 120}}
  - {name: right_thigh, parent: right_bracket, length: thigh, width: 0.02, height: 0.02, density: 1180.0,
     joint: {name: right_hip, axis: [0, 1, 0], lower_deg: -60, upper_deg: 45}}
  - {name: right_shin, parent: right_thigh, length: shin, width: 0.02, height: 0.02, density: 1180.0,
     joint: {name: right_knee, axis: [0, 1, 0], lower_deg: -50, upper_deg: 70}}
  - {name: right_foot, parent: right_shin, length: foot, width: 0.02, height: 0.02, density: 1180.0,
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

# One roll over the front-back edge, in 8 frames: the feet are the vertices of a regular
# tetrahedron of 38 cm side rolling about the edge on the world x axis (so the body turns in roll
# only). The left foot is on top and lands beyond the edge at frame 2; with four feet down the body
# crosses the edge; the right foot lifts after frame 5 and rises to the top. The body starts with
# the left leg vertical (roll atan(sqrt 2)) and ends rolled by 109.47 deg, the first pose mirrored
# in the vertical plane through the edge. comorph moves the body horizontally so the centre of mass
# stays 1.5 cm inside the support polygon, and the plan may grow by up to 10 % along x and y (kappa).
task:
  transcription: hermite
  collocation: 3
  frames: 8
  duration: 3.0
  friction_coefficient: 0.8
  initial_pose_deg: [85, -3, 132, -148, -85, -3, 132, -148, 0, -59, -30, 145, 0, -44, -20, 125]
  plan_scale: {lower: [1.0, 1.0, 1.0], upper: [1.1, 1.1, 1.0]}
  gait:
    type: roll
    feet: [front_toe, back_toe, right_toe, left_toe]  # edge foot at +x, edge foot at -x, back foot, top foot
    edge_length: 0.38
    base_height: 0.10
    base_rpy_deg: [54.7356103, 0.0, 0.0]
    four_foot_support: 0.42857143  # 3/7: frames 2 to 5 have all four feet down
    com_margin: 0.015
