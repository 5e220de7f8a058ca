# Maneuver suite: a 1 m circle at 0.25 m/s, from rest to rest (lateral 0.06 m/s^2)
# Run: sphere-ocp solve problems/suite/circle_r1_v025.yaml --out out/suite/circle_r1_v025
name: circle_r1_v025
robot: ../robot_paper.yaml
horizon:
  duration: 12.0                   # [s], fixed
discretisation:
  scheme: radau
  N: 120                          # 0.1 s mesh
  degree: 3
reference:
  kind: circle
  radius: 1.0                    # [m]
  speed: 0.25                    # [m/s]
  ramp_s: 1.0                    # smooth start and stop over 1 s
  start: rest
  stop: rest
cost:
  tracking: 1000.0
  effort: 0.01
limits:
  tau_max: 1.0                   # [N m]
initial:
  preset: reference_start
