# The paper's S-curve at 0.6 m/s along x for 6 s: a scenario of problems/design_paper.yaml.
# Run: sphere-ocp solve problems/design/s_curve_06.yaml --out out/s_curve_06
name: s_curve_06
robot: ../robot_paper.yaml
horizon:
  duration: 6.0                  # [s], fixed
discretisation:
  scheme: radau
  N: 60
  degree: 3
reference:
  kind: s_curve                  # x = A1 t, y = A2 exp(-sigma t) sin(omega t + phi)
  A1: 0.6
  A2: 0.1
  sigma: 0.01
  omega: 1.2566370614359172      # 0.4 pi [rad/s]
  phi: 0.0
cost:
  tracking: 1000.0
  effort: 0.01
limits:
  tau_max: 1.0                   # [N m]
initial:
  preset: reference_start
