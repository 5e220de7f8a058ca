# Maneuver suite: a straight line, rest to rest, cruising at 0.6 m/s
# Run: sphere-ocp solve problems/suite/line_start_stop.yaml --out out/suite/line_start_stop
name: line_start_stop
robot: ../robot_paper.yaml
horizon:
  duration: 8.0                   # [s], fixed
discretisation:
  scheme: radau
  N: 80                          # 0.1 s mesh
  degree: 3
reference:
  kind: line
  speed: 0.6
  ramp_s: 1.5
cost:
  tracking: 1000.0
  effort: 0.01
limits:
  tau_max: 1.0                   # [N m]
initial:
  preset: reference_start
