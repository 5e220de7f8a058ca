# The robot of the paper's Table 1 (SI units), with the default geometry.
# Loads to exactly RobotParams.paper().
r: 0.06          # omni wheel radius [m]
l: 0.25          # shell centre to wheel centre [m] (the paper's L2)
L2: 0.25         # accepted only if equal to l
L1: 0.20         # shell centre down to the platform's centre of gravity [m]
m1: 17.57        # platform [kg]
m2: 2.87         # shell [kg]
m3: 0.45         # each wheel [kg]
J_B1: [[0.78, 0.0, 0.0], [0.0, 0.78, 0.0], [0.0, 0.0, 0.78]]   # platform, about its COG [kg m^2]
J_B2: 0.13       # shell, isotropic [kg m^2]
J_B3: [0.001, 0.002]   # wheel (transverse, axial) [kg m^2]
alpha_deg: 45.0  # wheel elevation above the platform's equator [deg]
psi0_deg: 0.0    # azimuth of wheel 7 [deg]
g: 9.81          # [m/s^2]
