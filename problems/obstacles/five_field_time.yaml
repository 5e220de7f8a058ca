# From rest at the origin to rest at (5.0, 0.5) m in the least time, around a field of five zones.
# Run: sphere-ocp solve problems/obstacles/five_field_time.yaml --out out/five_field_time
name: five_field_time
robot: ../robot_paper.yaml
horizon:
  min: 1.0                       # [s]
  max: 30.0
cost:
  time: 1.0                      # J = t_f (+ effort * int sum tau^2 dt)
  effort: 0.0001
discretisation:
  scheme: radau
  N: 80                          # the longer routes: at 60 the shell turns 1.6e-3 rad off
  degree: 3
limits:
  tau_max: 0.5                   # [N m]
  speed_max: 30.0                # wheel speed [rad/s]
  tilt_max_deg: 30.0             # platform tilt from the vertical [deg]
obstacle_margin: 0.01            # [m] clearance of the shell from every zone
obstacles:                       # keep-out radius: radius + R + margin, R = l + r
  - {x: 1.0, y: 0.25, radius: 0.2}
  - {x: 2.0, y: -0.5, radius: 0.25}
  - {x: 2.2, y: 0.9, radius: 0.2}
  - {x: 3.3, y: 0.2, radius: 0.25}
  - {x: 4.2, y: -0.6, radius: 0.2}
initial:
  preset: zero                   # at rest at the origin, all angles 0
final:
  preset: rest
  x: 5.0
  y: 0.5
