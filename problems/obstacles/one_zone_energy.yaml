# From rest at the origin to rest at (3.0, 0.0) m in 8 s with the least energy from
# the battery (positive work and copper loss, with a motor), around one zone just off
# the straight line.
# Run: sphere-ocp solve problems/obstacles/one_zone_energy.yaml --out out/one_zone_energy
name: one_zone_energy
robot: ../robot_paper.yaml
horizon:
  duration: 8.0                 # [s]
cost:                            # J = positive work + copper loss [J]
  work: 1.0                      # int sum max(tau_j q_(6+j)', 0) dt
  copper_loss: 1.0               # + int sum R_m (tau_j / (G eta k_t))^2 dt
motor:                           # the copper loss makes a stalled wheel's torque cost energy
  catalog: ../motors.yaml
  name: bldc_24v_30w
  gearhead: planetary_2stage
  ratio: 14
  rotor_dynamics: true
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
