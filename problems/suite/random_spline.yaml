# Maneuver suite: a random smooth spline (seed 7) at 0.4 m/s (make_tables.py)
# Run: sphere-ocp solve problems/suite/random_spline.yaml --out out/suite/random_spline
name: random_spline
robot: ../robot_paper.yaml
horizon:
  duration: 14.0                   # [s], fixed
discretisation:
  scheme: radau
  N: 140                          # 0.1 s mesh
  degree: 3
reference:
  kind: csv
  file: random_spline.csv
cost:
  tracking: 1000.0
  effort: 0.01
limits:
  tau_max: 1.0                   # [N m]
initial:
  preset: reference_start
