# yaml-language-server: $schema=../../schema/graph.schema.json
# Paper Fig. 17 (sections 4.2, 5.4): localization. A delivery hexacopter flies the vertical
# mission (take off, climb, hover, land) or the 3-loop square spiral at 4 m/s in 1 m/s wind;
# its rotor speeds are measured as Count Every Rotation measures them from a camera on the
# pad at the cruise altitude (speed.measured), the six basic motions are inferred from them
# (classify.commands, out-of-fold predictions of a cross-validated SVM), and four estimators
# are scored against the simulator's truth: GPS alone, a constant-velocity Kalman filter on
# GPS, the trained LSTM alone, and ours (EKF: LSTM prediction + GPS update): the graph of
# experiments/erc/localize_vertical.yaml at 50 m.
# The model is trained by `eventpro train-lstm --out models/delivery_hex` (`just models`;
# `just paper-figures` trains it when missing or built by another executable).
# Ten seeds per case (repeats; the cases share them, so a seed's GPS realisation moves every
# case alike: with three, the take-off filters' gain over the KF read -1 % where 20 seeds give
# +10 %). Cases: <mission>_<altitude> (Fig. 17a at 50 m, 17b over 10-50 m), <mission>_accel_<a>
# (Fig. 17c, 50 m), <mission>_50_rtk (both GPS presets), <mission>_50_white (preset
# consumer_white: consumer GPS's total error per axis as white noise alone, no bias, the
# filters told so): what the GPS error structure does to every estimator.
name: fig17_localization
extends: ../erc/localize_vertical.yaml
set: { flight.altitude_m: 50, measured.distance_m: 50 }
repeats: 10
cases:
  vertical_10: { flight.altitude_m: 10, measured.distance_m: 10 }
  vertical_20: { flight.altitude_m: 20, measured.distance_m: 20 }
  vertical_30: { flight.altitude_m: 30, measured.distance_m: 30 }
  vertical_40: { flight.altitude_m: 40, measured.distance_m: 40 }
  vertical_50: {}
  spiral_10: { flight.mission: spiral, flight.altitude_m: 10, measured.distance_m: 10 }
  spiral_20: { flight.mission: spiral, flight.altitude_m: 20, measured.distance_m: 20 }
  spiral_30: { flight.mission: spiral, flight.altitude_m: 30, measured.distance_m: 30 }
  spiral_40: { flight.mission: spiral, flight.altitude_m: 40, measured.distance_m: 40 }
  spiral_50: { flight.mission: spiral }
  vertical_accel_1: { flight.accel_mps2: 1 }
  vertical_accel_3: { flight.accel_mps2: 3 }
  vertical_accel_4: { flight.accel_mps2: 4 }
  spiral_accel_1: { flight.mission: spiral, flight.accel_mps2: 1 }
  spiral_accel_3: { flight.mission: spiral, flight.accel_mps2: 3 }
  spiral_accel_4: { flight.mission: spiral, flight.accel_mps2: 4 }
  vertical_50_rtk: { flight.gps: rtk, ekf.gps: rtk, ekf_takeoff.gps: rtk, lstm.gps: rtk, kf.gps: rtk, kf_takeoff.gps: rtk }
  spiral_50_rtk: { flight.mission: spiral, flight.gps: rtk, ekf.gps: rtk, ekf_takeoff.gps: rtk, lstm.gps: rtk, kf.gps: rtk, kf_takeoff.gps: rtk }
  vertical_50_white: { flight.gps: consumer_white, ekf.gps: consumer_white, ekf_takeoff.gps: consumer_white, lstm.gps: consumer_white, kf.gps: consumer_white, kf_takeoff.gps: consumer_white }
  spiral_50_white: { flight.mission: spiral, flight.gps: consumer_white, ekf.gps: consumer_white, ekf_takeoff.gps: consumer_white, lstm.gps: consumer_white, kf.gps: consumer_white, kf_takeoff.gps: consumer_white }
