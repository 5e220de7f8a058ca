# From rest at the origin to rest at (1.5, 0.5) m in a fixed 6 s, with the least
# positive mechanical work of the wheels. The model is lossless, so over a free horizon
# the energy would fall towards zero as t_f grows: the horizon is fixed.
# The small effort term makes the optimum unique (without it, every plan that never
# brakes against its own motion costs the same work).
# Run: sphere-ocp solve problems/point_to_point_min_energy.yaml --out out/p2p_energy
name: point_to_point_min_energy
robot: robot_paper.yaml
horizon:
  duration: 6.0                  # [s], fixed
discretisation:
  scheme: radau
  N: 60
  degree: 3
cost:
  work: 1.0                      # J = int sum_j max(0, tau_j q_{6+j}') dt [J]
  effort: 0.001                  # + effort * int sum tau^2 dt
limits:
  tau_max: 0.5                   # [N m]
  speed_max: 30.0                # wheel speed [rad/s]
  tilt_max_deg: 30.0             # platform tilt from the vertical [deg]
initial:
  preset: zero                   # at rest at the origin, all angles 0
final:
  preset: rest
  x: 1.5
  y: 0.5
