# A planar test arm mixing all three actuation kinds: a four-bar at the shoulder (servo on
# the base), a linear actuator across the elbow, a rotary servo at the wrist.
name: mixed_arm
parameters:
  upper_length: {value: 0.35, lower: 0.2, upper: 0.5}
  crank: {value: 0.2, lower: 0.05, upper: 0.4}
  coupler: {value: 0.2, lower: 0.05, upper: 0.4}
  rocker_at: {value: 0.15, lower: 0.05, upper: 0.3}
  elbow_z: {value: 0.05, lower: 0.02, upper: 0.1}
links:
  - name: upper
    parent: base
    joint: {name: shoulder, axis: [0, -1, 0], anchor: start, lower_deg: -10, upper_deg: 190}
    length: upper_length
    width: 0.03
    height: 0.03
    density: 1200
  - name: fore
    parent: upper
    joint: {name: elbow, axis: [0, -1, 0], lower_deg: -170, upper_deg: 170}
    length: 0.3
    width: 0.03
    height: 0.03
    density: 1200
  - name: hand
    parent: fore
    joint: {name: wrist, axis: [0, -1, 0], lower_deg: -170, upper_deg: 170}
    length: 0.15
    width: 0.02
    height: 0.02
    density: 1200
payloads:
  - {name: load, link: hand, mass: 0.5}
end_effectors:
  - {name: tip, link: hand}
actuators:
  - type: fourbar
    name: shoulder_linkage
    joint: shoulder
    servo: {link: base, offset: [-0.1, 0.0, 0.0]}
    rocker: {link: upper, offset: [rocker_at, 0.0, 0.0]}
    crank_length: crank
    coupler_length: coupler
    servo_lower_deg: -60
    servo_upper_deg: 300
  - type: linear
    name: elbow_actuator
    body_length: 0.25
    stroke: 0.16
    attach_from: {link: upper, anchor: end, offset: [-0.18, 0.0, elbow_z]}
    attach_to: {link: fore, offset: [0.15, 0.0, elbow_z]}
  - {type: rotary, name: wrist_servo, joint: wrist}
task:
  frames: 6
  duration: 1.5
  initial_pose_deg: [100, -70, -50]
  targets:
    tip:
      - [0.25, 0.0, 0.30]
      - [0.30, 0.0, 0.32]
      - [0.35, 0.0, 0.33]
      - [0.40, 0.0, 0.33]
      - [0.45, 0.0, 0.32]
      - [0.50, 0.0, 0.30]
