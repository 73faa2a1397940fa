# A small non-planar test robot: skewed joint axes, a biarticular linear actuator spanning
# joints 2 and 3, a rotary servo, a tied parameter (one length used twice) and a payload.
name: spatial_arm
gravity: [0.3, -0.2, -9.81]
parameters:
  upper_length: {value: 0.35, lower: 0.2, upper: 0.5}
  fore_length: {value: 0.30, lower: 0.2, upper: 0.5}
  mono_z: {value: 0.06, lower: 0.02, upper: 0.12}
  bi_z: {value: 0.10, lower: 0.04, upper: 0.2}
  shoulder_height: {value: 0.05, lower: 0.0, upper: 0.1}
links:
  - name: yaw
    parent: base
    joint: {name: j_yaw, axis: [0, 0, 1], anchor: start, offset: [0, 0, shoulder_height]}
    length: 0.08
    width: 0.05
    height: 0.05
    density: 1500
  - name: upper
    parent: yaw
    joint: {name: j_shoulder, axis: [0.1, 1, 0.05], lower_deg: -150, upper_deg: 150}
    length: upper_length
    width: 0.04
    height: 0.03
    density: 2700
  - name: fore
    parent: upper
    joint: {name: j_elbow, axis: [0, 1, 0.2], offset: [0.0, 0.01, 0.0], lower_deg: -150, upper_deg: 150}
    length: fore_length
    width: 0.03
    height: 0.03
    density: 2700
  - name: hand
    parent: fore
    joint: {name: j_wrist, axis: [0.3, 0.9, 0.1], lower_deg: -150, upper_deg: 150}
    length: upper_length
    width: 0.02
    height: 0.02
    density: 2000
payloads:
  - {name: tool, link: hand, anchor: end, offset: [0.01, 0.0, 0.02], mass: 1.5}
end_effectors:
  - {name: tip, link: hand, anchor: end}
actuators:
  - {type: rotary, name: yaw_servo, joint: j_yaw}
  - type: linear
    name: shoulder_mono
    body_length: 0.25
    stroke: 0.16
    attach_from: {link: yaw, offset: [-0.12, 0.0, 0.03]}
    attach_to: {link: upper, offset: [0.2, 0.0, mono_z]}
  - type: linear
    name: elbow_wrist_bi
    body_length: 0.25
    stroke: 0.2
    attach_from: {link: upper, anchor: end, offset: [-0.02, 0.0, bi_z]}
    attach_to: {link: hand, offset: [0.02, 0.0, bi_z]}
  - type: linear
    name: elbow_mono
    body_length: 0.2
    stroke: 0.16
    attach_from: {link: upper, anchor: end, offset: [-0.12, 0.0, -0.05]}
    attach_to: {link: fore, offset: [0.14, 0.0, -0.05]}
task:
  frames: 5
  duration: 1.0
  initial_pose_deg: [10, -20, 30, 10]
  targets:
    tip:
      - [1.008, 0.235, 0.003]
      - [0.988, 0.2883, 0.0198]
      - [0.9641, 0.3398, 0.0363]
      - [0.9367, 0.3892, 0.0523]
      - [0.9058, 0.4362, 0.0679]
