# From rest at the origin to rest at (2, 1) m in minimum time.
# Rest: every speed zero and the platform upright (q2 = q3 = 0).
# Run: sphere-ocp solve problems/point_to_point_min_time.yaml --out out/p2p
name: point_to_point_min_time
robot: robot_paper.yaml
horizon:
  min: 1.0                       # [s]
  max: 30.0
discretisation:
  scheme: radau
  N: 80
  degree: 3
cost:
  time: 1.0                      # J = t_f (+ effort * int sum tau^2 dt)
  effort: 0.0001
limits:
  tau_max: 0.5                   # [N m]
  speed_max: 30.0                # wheel speed [rad/s]
  tilt_max_deg: 30.0             # platform tilt from the vertical [deg]
initial:
  preset: zero                   # at rest at the origin, all angles 0
final:
  preset: rest
  x: 2.0
  y: 1.0
