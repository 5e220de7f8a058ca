# From rest at the origin to rest at (4.0, 1.0) m in the least time, around two staggered zones.
# Run: sphere-ocp solve problems/obstacles/two_zones_time.yaml --out out/two_zones_time
name: two_zones_time
robot: ../robot_paper.yaml
horizon:
  min: 1.0                       # [s]
  max: 30.0
cost:
  time: 1.0                      # J = t_f (+ effort * int sum tau^2 dt)
  effort: 0.0001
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
  - {x: 1.3, y: 0.2, radius: 0.3}
  - {x: 2.7, y: 0.9, radius: 0.3}
initial:
  preset: zero                   # at rest at the origin, all angles 0
final:
  preset: rest
  x: 4.0
  y: 1.0
