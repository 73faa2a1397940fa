# A test arm mixing revolute and prismatic joints: a turntable, a lift sliding along a skewed axis
# under a rotated joint frame, a shoulder, a telescoping forearm whose slide runs along the link
# (its length a design parameter), a wrist; servos on the revolute joints, linear motors along the
# prismatic ones (rated), a linear actuator across the shoulder, a payload at the hand.
name: prismatic_arm
gravity: [0.2, -0.1, -9.81]
parameters:
  fore_length: {value: 0.30, lower: 0.2, upper: 0.45}
  lift_x: {value: 0.02, lower: 0.0, upper: 0.05}
  bicep_z: {value: 0.05, lower: 0.03, upper: 0.1}
links:
  - name: turntable
    parent: base
    joint: {name: j_turn, axis: [0, 0, 1], anchor: start, lower_deg: -170, upper_deg: 170}
    length: 0.1
    width: 0.08
    height: 0.05
    density: 1500
  - name: carriage
    parent: turntable
    joint: {name: j_lift, type: prismatic, axis: [0.1, 0.05, 1], offset: [lift_x, 0, 0.02], rpy_deg: [5, -10, 15], lower: -0.05, upper: 0.25, velocity_limit: 0.6}
    length: 0.12
    width: 0.05
    height: 0.04
    mass: 0.8
    com: [0.05, 0.01, -0.005]
    inertia: [0.0008, 0.0011, 0.0012, 0.00005, -0.00002, 0.00001]
  - name: upper
    parent: carriage
    joint: {name: j_shoulder, axis: [0, 1, 0.1], lower_deg: -150, upper_deg: 150}
    length: 0.3
    width: 0.04
    height: 0.03
    density: 2700
  - name: fore
    parent: upper
    joint: {name: j_telescope, type: prismatic, axis: [1, 0, 0], lower: -0.1, upper: 0.15}
    length: fore_length
    width: 0.03
    height: 0.03
    density: 2700
  - name: hand
    parent: fore
    joint: {name: j_wrist, axis: [0.2, 0.9, 0.1], lower_deg: -150, upper_deg: 150}
    length: 0.08
    width: 0.02
    height: 0.02
    density: 2000
payloads:
  - {name: tool, link: hand, anchor: end, offset: [0.01, 0.0, 0.02], mass: 0.5}
end_effectors:
  - {name: tip, link: hand, anchor: end}
actuators:
  - {type: rotary, name: turn_servo, joint: j_turn}
  - {type: prismatic, name: lift_motor, joint: j_lift, max_force: 400, max_speed: 0.5}
  - {type: linear, name: bicep, body_length: 0.2, stroke: 0.2, attach_from: {link: carriage, offset: [0.02, 0, 0.06]}, attach_to: {link: upper, offset: [0.2, 0, bicep_z]}}
  - {type: rotary, name: shoulder_servo, joint: j_shoulder}
  - {type: prismatic, name: telescope_motor, joint: j_telescope, max_force: 300}
  - {type: rotary, name: wrist_servo, joint: j_wrist}
task:
  frames: 6
  duration: 1.5
  initial_pose_deg: [10, 0.08, 30, 0.02, -20]
  targets:
    tip:
      - [0.55, 0.10, 0.35]
      - [0.56, 0.12, 0.33]
      - [0.57, 0.14, 0.31]
      - [0.58, 0.16, 0.30]
      - [0.59, 0.18, 0.29]
      - [0.60, 0.20, 0.28]
