# Maneuver suite: a tight 0.25 m circle at 0.6 m/s (lateral 1.44 m/s^2): the torque limit binds
# Run: sphere-ocp solve problems/suite/circle_r025_v06.yaml --out out/suite/circle_r025_v06
name: circle_r025_v06
robot: ../robot_paper.yaml
horizon:
  duration: 10.0                   # [s], fixed
discretisation:
  scheme: radau
  N: 100                          # 0.1 s mesh
  degree: 3
reference:
  kind: circle
  radius: 0.25
  speed: 0.6
  ramp_s: 2.0
cost:
  tracking: 1000.0
  effort: 0.01
limits:
  tau_max: 1.0                   # [N m]
initial:
  preset: reference_start
