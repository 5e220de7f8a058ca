# A perfect plant: the plan's own robot, no friction, no sensor noise, no delay.
# Open loop on it replays the plan; a controller should keep it there.
name: nominal
rate_hz: 100                     # control rate [Hz]
seed: 0
