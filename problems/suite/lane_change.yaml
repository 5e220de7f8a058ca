# Maneuver suite: a lane change: 1 m sideways over 2 m forward, at 0.4 m/s
# Run: sphere-ocp solve problems/suite/lane_change.yaml --out out/suite/lane_change
name: lane_change
robot: ../robot_paper.yaml
horizon:
  duration: 8.0                   # [s], fixed
discretisation:
  scheme: radau
  N: 80                          # 0.1 s mesh
  degree: 3
reference:
  kind: lane_change
  offset: 1.0                    # [m], to the left
  transition: 2.0                # forward length of the change [m]
  at: 0.6                        # travel at which it starts [m]
  speed: 0.4
  ramp_s: 1.0
cost:
  tracking: 1000.0
  effort: 0.01
limits:
  tau_max: 1.0                   # [N m]
initial:
  preset: reference_start
