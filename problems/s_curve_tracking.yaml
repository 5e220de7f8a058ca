# Track the paper's S-curve for 10 s from the spec's initial state.
# Run: sphere-ocp solve problems/s_curve_tracking.yaml --out out/s_curve
name: s_curve_tracking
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
limits:
  tau_max: 1.0                   # |tau_j| <= 1 N m
initial:
  preset: reference_start        # x = y = 0, angles 0, quat (1,0,0,0), w1 = 0, rolling at x_r'(0)
