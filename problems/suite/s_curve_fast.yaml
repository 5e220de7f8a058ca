# Maneuver suite: the paper's S-curve at 2.5 times its speed and twice its frequency
# Run: sphere-ocp solve problems/suite/s_curve_fast.yaml --out out/suite/s_curve_fast
name: s_curve_fast
robot: ../robot_paper.yaml
horizon:
  duration: 8.0                   # [s], fixed
discretisation:
  scheme: radau
  N: 80                          # 0.1 s mesh
  degree: 3
reference:
  kind: s_curve
  A1: 0.5
  A2: 0.1
  sigma: 0.01
  omega: 2.5132741228718345     # 0.8 pi [rad/s]
  phi: 0.0
cost:
  tracking: 1000.0
  effort: 0.01
limits:
  tau_max: 1.0                   # [N m]
initial:
  preset: reference_start
