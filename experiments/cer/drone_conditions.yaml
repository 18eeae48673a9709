# Count Every Rotation on the simulated hexacopter across the issue's outdoor conditions:
# distance 10-50 m x view angle 0-40 degrees x illumination L2-L5 (100 to 100,000 lux).
# 48 trials; each row of the speed_estimates table carries its trial.
extends: drone.yaml
name: cer_drone_conditions
sweep:
  cam.distance_m: [10, 20, 30, 50]
  cam.view_angle_deg: [0, 20, 40]
  cam.lux: [100, 1000, 10000, 100000]
