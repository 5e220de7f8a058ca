# Maneuver suite: a figure-eight of Gerono, 2 m long, 0.35 m/s mean speed (0.51 m/s peak)
# Run: sphere-ocp solve problems/suite/figure_eight.yaml --out out/suite/figure_eight
name: figure_eight
robot: ../robot_paper.yaml
horizon:
  duration: 16.0                   # [s], fixed
discretisation:
  scheme: radau
  N: 160                          # 0.1 s mesh
  degree: 3
reference:
  kind: figure_eight
  size: 1.0                      # lobe size a: 2a long, a wide [m]
  speed: 0.35
  ramp_s: 1.5
cost:
  tracking: 1000.0
  effort: 0.01
limits:
  tau_max: 1.0                   # [N m]
initial:
  preset: reference_start
