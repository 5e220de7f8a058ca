# The S-curve driven by a small 12 V brushed motor through a 5.2:1 gearhead: the
# motor's envelope |tau| <= G eta k_t min(I_max, (V - k_e G |w|) / R_m) binds
# (peak 0.095 N m at the wheel against 0.21 N m the unconstrained plan asks for),
# and the copper loss of the motors is part of the cost.
# Run: sphere-ocp solve problems/s_curve_tracking_motor.yaml --out out/s_curve_motor
name: s_curve_tracking_motor
robot: robot_paper.yaml          # relative to this file (or an inline mapping)
horizon:
  duration: 10.0                 # [s], fixed
discretisation:
  scheme: radau                  # radau | trapezoidal | hermite-simpson
  N: 100                         # mesh intervals
  degree: 3                      # Radau polynomial degree (1..5)
reference:
  kind: s_curve                  # x = A1 t, y = A2 exp(-sigma t) sin(omega t + phi), q4 = 0
  A1: 0.2
  A2: 0.1
  sigma: 0.01
  omega: 1.2566370614359172      # 0.4 pi [rad/s]
  phi: 0.0
cost:                            # J = int tracking*(ex^2 + ey^2 + q4^2) + effort*sum tau^2 dt
  tracking: 1000.0
  effort: 0.01
  copper_loss: 0.01              # + copper_loss * int sum_j R_m (tau_j / (G eta k_t))^2 dt [J]
limits:
  tau_max: 1.0                   # |tau_j| <= 1 N m (the motor's envelope is tighter)
motor:
  catalog: motors.yaml           # relative to this file
  name: brushed_12v_10w          # a motor of the catalog
  gearhead: planetary_1stage     # a gearhead of the catalog
  ratio: 5.2                     # one of its ratios
  rotor_dynamics: true           # model the rotors (spinning at G times the wheel rate)
initial:
  preset: reference_start        # x = y = 0, angles 0, quat (1,0,0,0), w1 = 0, rolling at x_r'(0)
