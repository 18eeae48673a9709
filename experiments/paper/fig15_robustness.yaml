# yaml-language-server: $schema=../../schema/graph.schema.json
# Paper Fig. 15 (section 5.2.3, robustness): RMAE of EventPro, Ev-Tach and EEPPR on the
# simulated hexacopter against rotor speed (a), distance (b), view angle (c) and
# illumination L1-L5 (d). One axis moves per case (`<axis>_<value>`), the others stay at
# 3000 RPM, 10 m, 0 degrees, L3 (1000 lux). Same graph as fig14_overall's outdoor case.
extends: fig14_overall.yaml
name: fig15_robustness
repeats: 2
set:
  cam.scene: drone
  cam.distance_m: 10
  cam.duration_s: 0.6
  seg.propellers: 6
  aoi.propellers: 6
  filter.polarity_balance: 0.5
  batch.min_rim_travel_px: 400
  batch.max_bundles: 40
  batch.sample_events: 1000
sweep: {}
cases:
  rpm_2000: { cam.rpm: 2000 }
  rpm_4000: { cam.rpm: 4000 }
  rpm_6000: { cam.rpm: 6000 }
  rpm_8000: { cam.rpm: 8000 }
  rpm_10000: { cam.rpm: 10000 }
  distance_10: { cam.distance_m: 10 }
  distance_20: { cam.distance_m: 20 }
  distance_30: { cam.distance_m: 30 }
  distance_40: { cam.distance_m: 40 }
  distance_50: { cam.distance_m: 50 }
  distance_60: { cam.distance_m: 60 }
  angle_0: { cam.view_angle_deg: 0 }
  angle_20: { cam.view_angle_deg: 20 }
  angle_40: { cam.view_angle_deg: 40 }
  angle_60: { cam.view_angle_deg: 60 }
  lux_10: { cam.lux: 10 }
  lux_100: { cam.lux: 100 }
  lux_1000: { cam.lux: 1000 }
  lux_10000: { cam.lux: 10000 }
  lux_100000: { cam.lux: 100000 }
