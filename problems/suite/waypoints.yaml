# Maneuver suite: through six waypoints at 0.35 m/s, from rest to rest; the points set
# the horizon (a smooth C2 spline, the speed along it a smoothstep between the points)
# Run: sphere-ocp solve problems/suite/waypoints.yaml --out out/suite/waypoints
name: waypoints
robot: ../robot_paper.yaml
discretisation:
  scheme: radau
  N: 200                          # 0.103 s mesh
  degree: 3
reference:
  kind: waypoints
  speed: 0.35                     # [m/s] at the interior points; rest at both ends
  points:
    - {x: 0.0, y: 0.0}
    - {x: 1.0, y: 0.3}
    - {x: 2.0, y: 0.0}
    - {x: 2.5, y: -0.8}
    - {x: 2.0, y: -1.5}
    - {x: 1.0, y: -1.2}
cost:
  tracking: 1000.0
  effort: 0.01
limits:
  tau_max: 1.0                   # [N m]
initial:
  preset: reference_start
