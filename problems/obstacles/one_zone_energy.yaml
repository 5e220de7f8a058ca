# From rest at the origin to rest at (3.0, 0.0) m in 8 s with the least positive
# work, around one zone just off the straight line.
# Run: sphere-ocp solve problems/obstacles/one_zone_energy.yaml --out out/one_zone_energy
name: one_zone_energy
robot: ../robot_paper.yaml
horizon:
  duration: 8.0                 # [s]
cost:
  work: 1.0                      # J = int sum max(tau_j q_(6+j)', 0) dt [J]
  effort: 0.001                  # + a small effort term that makes the optimum unique
discretisation:
  scheme: radau
  N: 60
  degree: 3
limits:
  tau_max: 0.5                   # [N m]
  speed_max: 30.0                # wheel speed [rad/s]
  tilt_max_deg: 30.0             # platform tilt from the vertical [deg]
obstacle_margin: 0.01            # [m] clearance of the shell from every zone
obstacles:                       # keep-out radius: radius + R + margin, R = l + r
  - {x: 1.5, y: 0.1, radius: 0.3}
initial:
  preset: zero                   # at rest at the origin, all angles 0
final:
  preset: rest
  x: 3.0
  y: 0.0
guess:
  kind: straight                 # the shortest route around the zones (visibility graph)
