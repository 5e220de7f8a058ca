# A second robot for the maneuver suite: Table 1's masses and inertias with other
# geometry. The wheels sit lower (35.26 deg: their axes are mutually orthogonal),
# turned by 30 deg, and the pendulum is half as long (L1 = 0.1 m), so the platform
# tilts further for the same acceleration: its steady-acceleration limit is about
# 2.2 m/s^2 (docs/analytic_oracle.md) against 4.8 m/s^2 for the paper's robot.
r: 0.06          # omni wheel radius [m]
l: 0.25          # shell centre to wheel centre [m]
L1: 0.10         # shell centre down to the platform's centre of gravity [m]
m1: 17.57        # platform [kg]
m2: 2.87         # shell [kg]
m3: 0.45         # each wheel [kg]
J_B1: [[0.78, 0.0, 0.0], [0.0, 0.78, 0.0], [0.0, 0.0, 0.78]]   # platform, about its COG [kg m^2]
J_B2: 0.13       # shell, isotropic [kg m^2]
J_B3: [0.001, 0.002]   # wheel (transverse, axial) [kg m^2]
alpha_deg: 35.26 # wheel elevation above the platform's equator [deg]
psi0_deg: 30.0   # azimuth of wheel 7 [deg]
g: 9.81          # [m/s^2]
