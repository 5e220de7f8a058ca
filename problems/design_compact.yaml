# A second design study: the compact robot's pendulum length L1 and the gear ratio of
# its 30 W brushless motors, chosen with its plan around two zones for the least energy
# from the battery (positive work plus copper loss). The scenario's robot is replaced by
# this file's; its motor by this file's, at the designed ratio.
# Run: sphere-ocp design problems/design_compact.yaml --out out/design_compact
name: design_compact
robot: robot_compact.yaml
motor:
  catalog: motors.yaml
  name: bldc_24v_30w
  gearhead: planetary_2stage     # its efficiency; the ratio is continuous in the design
variables:
  L1: {lower: 0.06, upper: 0.20, start: 0.10}          # [m]
  ratio: {lower: 5.0, upper: 60.0, start: 14.0}        # motor speed / wheel speed
scenarios:
  - file: obstacles/two_zones_energy.yaml
objective: energy
