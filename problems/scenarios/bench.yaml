# The closed-loop benchmark's scenario: a plant that is not the model,
# noisy sensors and one sample of delay. Each run draws its own errors from (seed, run).
name: bench
parameters:
  all: [-0.1, 0.1]               # +-10% on m1, m2, m3, J_B1, J_B2, J_B3 and L1, uniform per run
friction:
  viscous: 0.002                 # [N m s/rad] at each wheel, against its rate
noise:                           # standard deviations of the measured state
  position: 0.001                # [m] on x and y
  angles_deg: 0.5                # [deg] on the platform angles and the shell's orientation
  rates: 0.01                    # 1% of each speed's largest magnitude along the plan
delay: 1                         # control samples between a measurement and its torque
rate_hz: 100                     # [Hz]
seed: 0
divergence:
  position: 0.5                  # [m] from the plan's shell centre
  tilt_deg: 60                   # [deg] platform tilt from the vertical
