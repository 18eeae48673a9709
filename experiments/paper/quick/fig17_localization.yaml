# Quick profile of Fig. 17 (CI smoke test): one-loop spiral and the vertical flight at 20 m,
# the quick model (`models/delivery_hex_quick`, few flights and epochs).
extends: ../fig17_localization.yaml
repeats: 1
set: { flight.loops: 1, ekf.model_file: ../../../models/delivery_hex_quick/lstm.json, ekf_takeoff.model_file: ../../../models/delivery_hex_quick/lstm.json, lstm.model_file: ../../../models/delivery_hex_quick/lstm.json }
cases:
  vertical_20: { flight.altitude_m: 20, measured.distance_m: 20 }
  spiral_20: { flight.mission: spiral, flight.altitude_m: 20, measured.distance_m: 20 }
  spiral_20_white: { flight.mission: spiral, flight.altitude_m: 20, measured.distance_m: 20, flight.gps: consumer_white, ekf.gps: consumer_white, ekf_takeoff.gps: consumer_white, lstm.gps: consumer_white, kf.gps: consumer_white, kf_takeoff.gps: consumer_white }
