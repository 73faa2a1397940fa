# A design study of the manipulator (spec.yaml): how much actuator force does force-driven co-design
# save, and what does it cost in mass, as the payload goes from 1 to 8 kg? Run it with
#     comorph sweep examples/manipulator_linear/study.yaml
# (one case per payload, each a full run directory under runs/manipulator_payloads/, then
# study.csv, study.json and study.html there; see "Design studies" in the README).
name: manipulator_payloads
spec: spec.yaml
vary:
  grid:
    payloads.object.mass: [1, 2, 3, 4, 5, 6, 7, 8]  # kg, the object in the gripper
run:
  iterations: 150
  mode: force
  strategy: minimax
  verify: true
  report: true
pareto: [peak, mass]
