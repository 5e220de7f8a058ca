# From rest at the origin to rest at (4.0, 0.0) m in the least time, around three zones in a slalom.
# Run: sphere-ocp solve problems/obstacles/three_gates_time.yaml --out out/three_gates_time
name: three_gates_time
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
  - {x: 1.2, y: -0.45, radius: 0.25}
  - {x: 2.1, y: 0.5, radius: 0.25}
  - {x: 3.0, y: -0.4, radius: 0.25}
initial:
  preset: zero                   # at rest at the origin, all angles 0
final:
  preset: rest
  x: 4.0
  y: 0.0
