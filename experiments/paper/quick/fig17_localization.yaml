# Quick profile of Fig. 17 (CI smoke test): one-loop spiral and the vertical flight at 20 m,
# the quick model (`models/delivery_hex_quick`, few flights and epochs).
extends: ../fig17_localization.yaml
repeats: 1
set: { flight.loops: 1, ekf.model_file: ../../../models/delivery_hex_quick/lstm.json, lstm.model_file: ../../../models/delivery_hex_quick/lstm.json }
cases:
  vertical_20: { flight.altitude_m: 20, measured.distance_m: 20 }
  spiral_20: { flight.mission: spiral, flight.altitude_m: 20, measured.distance_m: 20 }
  spiral_20_white: { flight.mission: spiral, flight.altitude_m: 20, measured.distance_m: 20, flight.gps_model: { rate_hz: 5, latency_s: 0.12, bias_sigma_h_m: 0, bias_sigma_v_m: 0, bias_tau_s: 30, white_sigma_h_m: 1.118, white_sigma_v_m: 2.236 }, ekf.gps_sigma_h_m: 1.118, ekf.gps_sigma_v_m: 2.236, lstm.gps_sigma_h_m: 1.118, lstm.gps_sigma_v_m: 2.236, kf.gps_sigma_h_m: 1.118, kf.gps_sigma_v_m: 2.236 }
