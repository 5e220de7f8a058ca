# Maneuver suite: an Archimedean spiral from 0.3 m to 1.2 m radius at 0.3 m/s (make_tables.py)
# Run: sphere-ocp solve problems/suite/spiral.yaml --out out/suite/spiral
name: spiral
robot: ../robot_paper.yaml
horizon:
  duration: 16.0                   # [s], fixed
discretisation:
  scheme: radau
  N: 160                          # 0.1 s mesh
  degree: 3
reference:
  kind: csv
  file: spiral.csv
cost:
  tracking: 1000.0
  effort: 0.01
limits:
  tau_max: 1.0                   # [N m]
initial:
  preset: reference_start
