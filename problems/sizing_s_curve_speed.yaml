# What motor does the paper's robot need, and up to what speed?
# The paper's S-curve scaled in speed: A1 from 0.2 to 1.0 m/s with omega/A1 and
# sigma/A1 held fixed and the duration scaled by 1/A1, so the path keeps its shape
# (2 m forward, the same lateral wave). Each point is a torque-limited tracking plan;
# the cheapest feasible motor x gear of the catalog is named at each speed.
# Run: sphere-ocp sweep problems/sizing_s_curve_speed.yaml --out out/sizing --workers 2
name: sizing_s_curve_speed
problem: s_curve_sizing.yaml     # S-curve tracking with the torque limit at the paper's 20 N m
motors: motors.yaml
axes:
  - name: s_curve.speed          # A1 [m/s]; the chain direction (warm starts run along it)
    values: {from: 0.2, to: 1.0, num: 9}
discretisation:
  N: 200                         # every plan certified here (N = 100: the same figures within 0.2%, but the certificates fail above 0.8 m/s)
