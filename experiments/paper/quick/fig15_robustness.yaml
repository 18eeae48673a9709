# Quick profile of Fig. 15 (CI smoke test): two points per axis, one trial each, 0.3 s.
extends: ../fig15_robustness.yaml
repeats: 1
set: { cam.duration_s: 0.3, eeppr.read_us: 250000 }
cases:
  rpm_3000: { cam.rpm: 3000 }
  rpm_6000: { cam.rpm: 6000 }
  distance_10: { cam.distance_m: 10 }
  distance_30: { cam.distance_m: 30 }
  angle_0: { cam.view_angle_deg: 0 }
  angle_40: { cam.view_angle_deg: 40 }
  lux_100: { cam.lux: 100 }
  lux_10000: { cam.lux: 10000 }
