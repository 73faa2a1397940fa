# Large quadruped with linear actuators (Ha et al. 2018, section 5.3), the slow task (0.15 m a step)
# as a walk made for continuous time: 4 s a cycle, a third of every foot's slot with all four feet
# down, the body's zero-moment point 3 cm inside the support, 2 cm least moment arms (README,
# "Motion in continuous time"). slow.yaml is the paper's 2 s walk in the paper's transcription.
# A 1.2 m, 58 kg body on four 4-DoF digitigrade legs, 89.7 kg in all. Every joint turns about -y
# (a pitch angle of -90 deg points a link straight down); links are boxes along their local x
# from their joint, and their local z is the "vertical" offset of an attachment point. Each leg:
# body -> hip (15 cm) -> thigh (30 cm) -> shin (30 cm) -> foot (20 cm), so the shoulder is
# 0.95 m high at rest (legs straight); the walk is crouched, the hip joints 0.75 m above ground.
# The rear legs zig-zag with the knee forward, the front legs are their mirror image (knee back).
# Four linear actuators per leg, 25 cm body and 16 cm stroke (as the manipulator's):
#   hip_a, hip_b: body -> thigh, biarticular across both hip joints (body_hip and hip_thigh);
#                 hip_a runs down in front of the hip joint (moment arms ~12 and 13 cm),
#                 hip_b slants from the body's end to behind the thigh (~9 and 5 cm), so
#                 together they drive the two hip joints independently;
#   knee, ankle:  monoarticular, thigh -> shin and shin -> foot, 4 to 6 cm moment arms.
# Left and right legs share every parameter name (a left-right symmetric design); front and rear
# legs have their own: 8 lengths and 16 attachment coordinates (x on the body, z on a link), as
# the paper's Table 1. The along-link positions were chosen so every actuator is near mid-stroke
# over both tasks; the same robot is in slow.yaml and fast.yaml, only the task differs.

name: quadruped_linear_slow_continuous
gravity: [0.0, 0.0, -9.81]
base: {name: body, type: floating, length: 1.2, width: 0.4, height: 0.2, mass: 58.0}

parameters:
  # link lengths (m), front and rear legs
  front_hip: {value: 0.15, lower: 0.075, upper: 0.225}
  front_thigh: {value: 0.3, lower: 0.15, upper: 0.45}
  front_shin: {value: 0.3, lower: 0.15, upper: 0.45}
  front_foot: {value: 0.2, lower: 0.1, upper: 0.3}
  rear_hip: {value: 0.15, lower: 0.075, upper: 0.225}
  rear_thigh: {value: 0.3, lower: 0.15, upper: 0.45}
  rear_shin: {value: 0.3, lower: 0.15, upper: 0.45}
  rear_foot: {value: 0.2, lower: 0.1, upper: 0.3}
  # actuator attachment coordinates (m): x of the body point from the body centre, z on a link
  front_hip_a_body_x: {value: 0.373, lower: 0.223, upper: 0.523}
  front_hip_a_thigh_z: {value: 0.02, lower: -0.13, upper: 0.17}
  front_hip_b_body_x: {value: 0.6, lower: 0.45, upper: 0.75}
  front_hip_b_thigh_z: {value: 0.109, lower: -0.041, upper: 0.259}
  front_knee_thigh_z: {value: -0.089, lower: -0.239, upper: 0.061}
  front_knee_shin_z: {value: -0.089, lower: -0.239, upper: 0.061}
  front_ankle_shin_z: {value: -0.005, lower: -0.155, upper: 0.145}
  front_ankle_foot_z: {value: 0.046, lower: -0.104, upper: 0.196}
  rear_hip_a_body_x: {value: -0.373, lower: -0.523, upper: -0.223}
  rear_hip_a_thigh_z: {value: -0.02, lower: -0.17, upper: 0.13}
  rear_hip_b_body_x: {value: -0.6, lower: -0.75, upper: -0.45}
  rear_hip_b_thigh_z: {value: -0.109, lower: -0.259, upper: 0.041}
  rear_knee_thigh_z: {value: 0.089, lower: -0.061, upper: 0.239}
  rear_knee_shin_z: {value: 0.089, lower: -0.061, upper: 0.239}
  rear_ankle_shin_z: {value: 0.005, lower: -0.145, upper: 0.155}
  rear_ankle_foot_z: {value: -0.046, lower: -0.196, upper: 0.104}

links:
  # left front leg
  - name: lf_hip
    parent: body
    joint: {name: lf_body_hip, axis: [0, -1, 0], anchor: start, offset: [0.5, 0.2, -0.1], lower_deg: -150, upper_deg: -30}
    length: front_hip
    width: 0.07
    height: 0.07
    density: 1700.0
  - name: lf_thigh
    parent: lf_hip
    joint: {name: lf_hip_thigh, axis: [0, -1, 0], anchor: end, lower_deg: -120, upper_deg: 90}
    length: front_thigh
    width: 0.07
    height: 0.07
    density: 1700.0
  - name: lf_shin
    parent: lf_thigh
    joint: {name: lf_knee, axis: [0, -1, 0], anchor: end, lower_deg: 0, upper_deg: 160}
    length: front_shin
    width: 0.07
    height: 0.07
    density: 1700.0
  - name: lf_foot
    parent: lf_shin
    joint: {name: lf_ankle, axis: [0, -1, 0], anchor: end, lower_deg: -160, upper_deg: 0}
    length: front_foot
    width: 0.07
    height: 0.07
    density: 1700.0
  # right front leg
  - name: rf_hip
    parent: body
    joint: {name: rf_body_hip, axis: [0, -1, 0], anchor: start, offset: [0.5, -0.2, -0.1], lower_deg: -150, upper_deg: -30}
    length: front_hip
    width: 0.07
    height: 0.07
    density: 1700.0
  - name: rf_thigh
    parent: rf_hip
    joint: {name: rf_hip_thigh, axis: [0, -1, 0], anchor: end, lower_deg: -120, upper_deg: 90}
    length: front_thigh
    width: 0.07
    height: 0.07
    density: 1700.0
  - name: rf_shin
    parent: rf_thigh
    joint: {name: rf_knee, axis: [0, -1, 0], anchor: end, lower_deg: 0, upper_deg: 160}
    length: front_shin
    width: 0.07
    height: 0.07
    density: 1700.0
  - name: rf_foot
    parent: rf_shin
    joint: {name: rf_ankle, axis: [0, -1, 0], anchor: end, lower_deg: -160, upper_deg: 0}
    length: front_foot
    width: 0.07
    height: 0.07
    density: 1700.0
  # left rear leg
  - name: lh_hip
    parent: body
    joint: {name: lh_body_hip, axis: [0, -1, 0], anchor: start, offset: [-0.5, 0.2, -0.1], lower_deg: -150, upper_deg: -30}
    length: rear_hip
    width: 0.07
    height: 0.07
    density: 1700.0
  - name: lh_thigh
    parent: lh_hip
    joint: {name: lh_hip_thigh, axis: [0, -1, 0], anchor: end, lower_deg: -90, upper_deg: 120}
    length: rear_thigh
    width: 0.07
    height: 0.07
    density: 1700.0
  - name: lh_shin
    parent: lh_thigh
    joint: {name: lh_knee, axis: [0, -1, 0], anchor: end, lower_deg: -160, upper_deg: 0}
    length: rear_shin
    width: 0.07
    height: 0.07
    density: 1700.0
  - name: lh_foot
    parent: lh_shin
    joint: {name: lh_ankle, axis: [0, -1, 0], anchor: end, lower_deg: 0, upper_deg: 160}
    length: rear_foot
    width: 0.07
    height: 0.07
    density: 1700.0
  # right rear leg
  - name: rh_hip
    parent: body
    joint: {name: rh_body_hip, axis: [0, -1, 0], anchor: start, offset: [-0.5, -0.2, -0.1], lower_deg: -150, upper_deg: -30}
    length: rear_hip
    width: 0.07
    height: 0.07
    density: 1700.0
  - name: rh_thigh
    parent: rh_hip
    joint: {name: rh_hip_thigh, axis: [0, -1, 0], anchor: end, lower_deg: -90, upper_deg: 120}
    length: rear_thigh
    width: 0.07
    height: 0.07
    density: 1700.0
  - name: rh_shin
    parent: rh_thigh
    joint: {name: rh_knee, axis: [0, -1, 0], anchor: end, lower_deg: -160, upper_deg: 0}
    length: rear_shin
    width: 0.07
    height: 0.07
    density: 1700.0
  - name: rh_foot
    parent: rh_shin
    joint: {name: rh_ankle, axis: [0, -1, 0], anchor: end, lower_deg: 0, upper_deg: 160}
    length: rear_foot
    width: 0.07
    height: 0.07
    density: 1700.0

end_effectors:
  - {name: lf_toe, link: lf_foot, anchor: end}
  - {name: rf_toe, link: rf_foot, anchor: end}
  - {name: lh_toe, link: lh_foot, anchor: end}
  - {name: rh_toe, link: rh_foot, anchor: end}

# Linear actuators of 1.0 m/s top speed: our assumption for hydraulic cylinders of the kind the paper
# cites (HyQ, Semini et al. 2011); it gives no speed. No force limit: the paper names no actuator.
# Each keeps a 2 cm moment arm about every joint it spans (min_moment_arm; the default 3 mm let a
# hip pair start nearly parallel on this walk, 9.4e4 N).
actuators:
  - {type: linear, name: lf_hip_a, body_length: 0.25, stroke: 0.16, max_speed: 1.0, min_moment_arm: 0.02,
     attach_from: {link: body, offset: [front_hip_a_body_x, 0.2, -0.116]},
     attach_to: {link: lf_thigh, offset: [0.241, 0.0, front_hip_a_thigh_z]}}
  - {type: linear, name: lf_hip_b, body_length: 0.25, stroke: 0.16, max_speed: 1.0, min_moment_arm: 0.02,
     attach_from: {link: body, offset: [front_hip_b_body_x, 0.2, -0.1]},
     attach_to: {link: lf_thigh, offset: [0.129, 0.0, front_hip_b_thigh_z]}}
  - {type: linear, name: lf_knee_act, body_length: 0.25, stroke: 0.16, max_speed: 1.0, min_moment_arm: 0.02,
     attach_from: {link: lf_thigh, anchor: end, offset: [-0.153, 0.0, front_knee_thigh_z]},
     attach_to: {link: lf_shin, offset: [0.153, 0.0, front_knee_shin_z]}}
  - {type: linear, name: lf_ankle_act, body_length: 0.25, stroke: 0.16, max_speed: 1.0, min_moment_arm: 0.02,
     attach_from: {link: lf_shin, anchor: end, offset: [-0.223, 0.0, front_ankle_shin_z]},
     attach_to: {link: lf_foot, offset: [0.117, 0.0, front_ankle_foot_z]}}
  - {type: linear, name: rf_hip_a, body_length: 0.25, stroke: 0.16, max_speed: 1.0, min_moment_arm: 0.02,
     attach_from: {link: body, offset: [front_hip_a_body_x, -0.2, -0.116]},
     attach_to: {link: rf_thigh, offset: [0.241, 0.0, front_hip_a_thigh_z]}}
  - {type: linear, name: rf_hip_b, body_length: 0.25, stroke: 0.16, max_speed: 1.0, min_moment_arm: 0.02,
     attach_from: {link: body, offset: [front_hip_b_body_x, -0.2, -0.1]},
     attach_to: {link: rf_thigh, offset: [0.129, 0.0, front_hip_b_thigh_z]}}
  - {type: linear, name: rf_knee_act, body_length: 0.25, stroke: 0.16, max_speed: 1.0, min_moment_arm: 0.02,
     attach_from: {link: rf_thigh, anchor: end, offset: [-0.153, 0.0, front_knee_thigh_z]},
     attach_to: {link: rf_shin, offset: [0.153, 0.0, front_knee_shin_z]}}
  - {type: linear, name: rf_ankle_act, body_length: 0.25, stroke: 0.16, max_speed: 1.0, min_moment_arm: 0.02,
     attach_from: {link: rf_shin, anchor: end, offset: [-0.223, 0.0, front_ankle_shin_z]},
     attach_to: {link: rf_foot, offset: [0.117, 0.0, front_ankle_foot_z]}}
  - {type: linear, name: lh_hip_a, body_length: 0.25, stroke: 0.16, max_speed: 1.0, min_moment_arm: 0.02,
     attach_from: {link: body, offset: [rear_hip_a_body_x, 0.2, -0.116]},
     attach_to: {link: lh_thigh, offset: [0.241, 0.0, rear_hip_a_thigh_z]}}
  - {type: linear, name: lh_hip_b, body_length: 0.25, stroke: 0.16, max_speed: 1.0, min_moment_arm: 0.02,
     attach_from: {link: body, offset: [rear_hip_b_body_x, 0.2, -0.1]},
     attach_to: {link: lh_thigh, offset: [0.129, 0.0, rear_hip_b_thigh_z]}}
  - {type: linear, name: lh_knee_act, body_length: 0.25, stroke: 0.16, max_speed: 1.0, min_moment_arm: 0.02,
     attach_from: {link: lh_thigh, anchor: end, offset: [-0.153, 0.0, rear_knee_thigh_z]},
     attach_to: {link: lh_shin, offset: [0.153, 0.0, rear_knee_shin_z]}}
  - {type: linear, name: lh_ankle_act, body_length: 0.25, stroke: 0.16, max_speed: 1.0, min_moment_arm: 0.02,
     attach_from: {link: lh_shin, anchor: end, offset: [-0.223, 0.0, rear_ankle_shin_z]},
     attach_to: {link: lh_foot, offset: [0.117, 0.0, rear_ankle_foot_z]}}
  - {type: linear, name: rh_hip_a, body_length: 0.25, stroke: 0.16, max_speed: 1.0, min_moment_arm: 0.02,
     attach_from: {link: body, offset: [rear_hip_a_body_x, -0.2, -0.116]},
     attach_to: {link: rh_thigh, offset: [0.241, 0.0, rear_hip_a_thigh_z]}}
  - {type: linear, name: rh_hip_b, body_length: 0.25, stroke: 0.16, max_speed: 1.0, min_moment_arm: 0.02,
     attach_from: {link: body, offset: [rear_hip_b_body_x, -0.2, -0.1]},
     attach_to: {link: rh_thigh, offset: [0.129, 0.0, rear_hip_b_thigh_z]}}
  - {type: linear, name: rh_knee_act, body_length: 0.25, stroke: 0.16, max_speed: 1.0, min_moment_arm: 0.02,
     attach_from: {link: rh_thigh, anchor: end, offset: [-0.153, 0.0, rear_knee_thigh_z]},
     attach_to: {link: rh_shin, offset: [0.153, 0.0, rear_knee_shin_z]}}
  - {type: linear, name: rh_ankle_act, body_length: 0.25, stroke: 0.16, max_speed: 1.0, min_moment_arm: 0.02,
     attach_from: {link: rh_shin, anchor: end, offset: [-0.223, 0.0, rear_ankle_shin_z]},
     attach_to: {link: rh_foot, offset: [0.117, 0.0, rear_ankle_foot_z]}}

actuator_groups:
  front: [lf_hip_a, lf_hip_b, lf_knee_act, lf_ankle_act, rf_hip_a, rf_hip_b, rf_knee_act, rf_ankle_act]
  rear: [lh_hip_a, lh_hip_b, lh_knee_act, lh_ankle_act, rh_hip_a, rh_hip_b, rh_knee_act, rh_ankle_act]

# One cycle of a walk, one foot in swing at a time, in 13 frames: the body moves 0.15 m forward
# at 0.0375 m/s while each foot in turn steps 0.15 m; cyclic. One quintic curve, its constraints
# at 3 collocation points per interval.
task:
  transcription: hermite
  collocation: 3
  frames: 13
  duration: 4.0
  cyclic: true
  friction_coefficient: 0.8
  initial_pose_deg: [-90.0, -45.0, 90.0, -65.0, -90.0, -45.0, 90.0, -65.0, -90.0, 45.0, -90.0, 65.0, -90.0, 45.0, -90.0, 65.0]
  gait:
    type: walk
    step_length: 0.15
    swing_height: 0.12
    base_height: 0.85
    four_foot_support: 0.333333
    com_margin: 0.03
    order: [lh_toe, lf_toe, rh_toe, rf_toe]
    footholds: {lf_toe: [0.45, 0.2], rf_toe: [0.45, -0.2], lh_toe: [-0.45, 0.2], rh_toe: [-0.45, -0.2]}
