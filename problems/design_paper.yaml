# The reference design study: the pendulum length L1, the wheels' elevation alpha and
# the gear ratio of a 30 W brushless motor, chosen together with three maneuvers' plans
# for the least continuous torque the motor must give (its largest RMS shaft torque).
# Run: sphere-ocp design problems/design_paper.yaml --out out/design_paper
name: design_paper
robot: robot_paper.yaml
motor:
  catalog: motors.yaml
  name: bldc_24v_30w
  gearhead: planetary_2stage     # its efficiency; the ratio is continuous in the design
variables:
  L1: {lower: 0.08, upper: 0.22, start: 0.20}          # [m]
  alpha_deg: {lower: 30.0, upper: 60.0, start: 45.0}   # [deg]
  ratio: {lower: 5.0, upper: 60.0, start: 19.0}        # motor speed / wheel speed
scenarios:
  - file: design/s_curve_06.yaml
  - file: suite/circle_r05_v04.yaml
  - file: point_to_point_min_energy.yaml
objective: rms_torque
