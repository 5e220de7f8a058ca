# A push mid S-curve: 5 N across the path (along +y) on the shell centre for 0.1 s,
# at t = 5 s of problems/s_curve_tracking.yaml's 10 s; otherwise a perfect plant.
# The target: back within 1 cm of the plan within 3 s.
name: push
push:
  time: 5.0                      # [s]
  duration: 0.1                  # [s]
  force: [0.0, 5.0]              # [Fx, Fy] in the world frame [N]: an impulse of 0.5 N s
rate_hz: 100                     # [Hz]
seed: 0
