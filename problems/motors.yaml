# Motor and gearhead catalog for `sphere-ocp size`.
#
# ILLUSTRATIVE VALUES, NOT A VENDOR'S DATA SHEET: typical figures for small
# brushed and brushless DC motors (10-60 W class, 12-24 V) and planetary
# gearheads, to show how the sizing works. Check a real data sheet before
# buying anything. Prices are a relative cost proxy, not quotes.
#
# Units are SI throughout:
#   k_t [N m/A] (so the back-EMF constant k_e = k_t [V s/rad]), R_m [ohm]
#   (terminal resistance), V [V] (supply), I_max [A] (drive current limit),
#   continuous_torque [N m], max_speed [rad/s], rotor_inertia [kg m^2].
# Stall torque k_t V / R_m and no-load speed V / k_t are derived, not given.
# A gearhead lists the reduction ratios it comes in (motor speed = ratio x
# wheel speed) and one efficiency for all of them.

motors:
  brushed_12v_10w:
    description: small 12 V brushed DC motor, about 10 W
    k_t: 0.0135           # 13.5 mN m/A
    R_m: 3.5
    V: 12.0               # no-load 889 rad/s (8490 rpm), stall 46 mN m
    I_max: 1.5            # peak torque 20 mN m
    continuous_torque: 0.010
    max_speed: 1100.0     # about 10500 rpm
    rotor_inertia: 4.0e-7 # 4 g cm^2
    price: 45
  brushed_24v_20w:
    description: 24 V brushed DC motor with precious-metal brushes, about 20 W
    k_t: 0.0234
    R_m: 2.3
    V: 24.0               # no-load 1026 rad/s (9800 rpm), stall 244 mN m
    I_max: 3.0            # peak torque 70 mN m
    continuous_torque: 0.028
    max_speed: 1460.0     # about 14000 rpm
    rotor_inertia: 1.08e-6
    price: 120
  bldc_24v_30w:
    description: 24 V slotted brushless DC motor, about 30 W (terminal values)
    k_t: 0.0255
    R_m: 1.2
    V: 24.0               # no-load 941 rad/s (8990 rpm), stall 510 mN m
    I_max: 5.0            # peak torque 128 mN m
    continuous_torque: 0.045
    max_speed: 1250.0     # about 12000 rpm
    rotor_inertia: 2.1e-6
    price: 150
  bldc_24v_60w:
    description: 24 V brushless DC motor, about 60 W (terminal values)
    k_t: 0.035
    R_m: 0.6
    V: 24.0               # no-load 686 rad/s (6550 rpm), stall 1.4 N m
    I_max: 8.0            # peak torque 0.28 N m
    continuous_torque: 0.09
    max_speed: 1050.0     # about 10000 rpm
    rotor_inertia: 9.0e-6
    price: 210

gearheads:
  planetary_1stage:
    description: one-stage planetary gearhead
    ratios: [3.7, 5.2]
    efficiency: 0.90
    price: 40
  planetary_2stage:
    description: two-stage planetary gearhead
    ratios: [14, 19, 27]
    efficiency: 0.81
    price: 55
  planetary_3stage:
    description: three-stage planetary gearhead
    ratios: [51, 100]
    efficiency: 0.73
    price: 70
