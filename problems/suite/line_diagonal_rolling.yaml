# Maneuver suite: a straight line at 45 deg, already rolling at 0.3 m/s, stopping at rest
# Run: sphere-ocp solve problems/suite/line_diagonal_rolling.yaml --out out/suite/line_diagonal_rolling
name: line_diagonal_rolling
robot: ../robot_paper.yaml
horizon:
  duration: 8.0                   # [s], fixed
discretisation:
  scheme: radau
  N: 80                          # 0.1 s mesh
  degree: 3
reference:
  kind: line
  heading_deg: 45.0
  speed: 0.3
  ramp_s: 1.0
  start: rolling
  stop: rest
cost:
  tracking: 1000.0
  effort: 0.01
limits:
  tau_max: 1.0                   # [N m]
initial:
  preset: reference_start
