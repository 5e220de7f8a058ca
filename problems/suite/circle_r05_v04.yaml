# Maneuver suite: a 0.5 m circle at 0.4 m/s, from rest to rest (lateral 0.32 m/s^2)
# Run: sphere-ocp solve problems/suite/circle_r05_v04.yaml --out out/suite/circle_r05_v04
name: circle_r05_v04
robot: ../robot_paper.yaml
horizon:
  duration: 10.0                   # [s], fixed
discretisation:
  scheme: radau
  N: 100                          # 0.1 s mesh
  degree: 3
reference:
  kind: circle
  radius: 0.5
  speed: 0.4
  ramp_s: 1.0
  direction: right
cost:
  tracking: 1000.0
  effort: 0.01
limits:
  tau_max: 1.0                   # [N m]
initial:
  preset: reference_start
