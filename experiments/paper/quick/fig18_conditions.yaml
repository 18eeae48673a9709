# Quick profile of Fig. 18a (CI smoke test): the one-loop spiral at 20 m in 0 and 2 m/s wind.
extends: ../fig18_conditions.yaml
repeats: 1
set: { flight.loops: 1, flight.altitude_m: 20, measured.distance_m: 20, ekf.model_file: ../../../models/delivery_hex_quick/lstm.json, ekf_takeoff.model_file: ../../../models/delivery_hex_quick/lstm.json, lstm.model_file: ../../../models/delivery_hex_quick/lstm.json }
cases:
  spiral_wind_0: { flight.mission: spiral, flight.wind: { speed_mps: 0 } }
  spiral_wind_2: { flight.mission: spiral, flight.wind: { speed_mps: 2 } }
