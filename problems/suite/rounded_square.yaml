# Maneuver suite: a 1.6 m square with rounded corners at 0.35 m/s (make_tables.py)
# Run: sphere-ocp solve problems/suite/rounded_square.yaml --out out/suite/rounded_square
name: rounded_square
robot: ../robot_paper.yaml
horizon:
  duration: 16.0                   # [s], fixed
discretisation:
  scheme: radau
  N: 160                          # 0.1 s mesh
  degree: 3
reference:
  kind: csv
  file: rounded_square.csv
cost:
  tracking: 1000.0
  effort: 0.01
limits:
  tau_max: 1.0                   # [N m]
initial:
  preset: reference_start
