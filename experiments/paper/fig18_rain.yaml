# yaml-language-server: $schema=../../schema/graph.schema.json
# Paper Fig. 18b (section 5.4): localization in rain, with the rotor speeds from Count Every
# Rotation on simulated events, so that rain degrades them as it degrades the camera. The
# flight and the speed pipeline are Fig. 16's events graph (fig16_events.yaml: the camera on
# the landing pad watches a delivery hexacopter fly the six basic motions at Slow speed from
# 15 m up; the vertical and spiral missions take off from the pad, where rotors a few metres
# above the camera fill the sensor); rain none / slight / moderate / severe streaks through
# the view. The commands are inferred from the same estimates; GPS alone, the
# constant-velocity KF, the LSTM alone and ours are scored against the truth, as in Fig. 17.
# Speeds and predicted commands reach the estimators 10 ms after their batch or window ends
# (input_delay_ms: above Count Every Rotation's measured latency plus features and SVM), not
# after their own wall-clock latency, so that the tables are the same run to run.
name: fig18_rain
extends: fig16_events.yaml
nodes:
  - id: cam
    params: { rain: none }
  # A 20 ms heatmap window (5 ms in Fig. 16's events graph): a raindrop crosses a cell once,
  # a blade four to five times in 20 ms, so the count test keeps rotors and drops rain
  # (docs/decisions.md: RMAE in severe rain 21 % at 5 ms, 0.30 % at 20 ms).
  - id: filter
    params: { window_us: 20000 }
  - id: commands
    params: { window_ms: 500 }
  - id: ekf
    op: fuse.ekf
    params: { model_file: ../../models/delivery_hex/lstm.json, gps: consumer, input_delay_ms: 10 }
    inputs: { speeds: speed.estimates, gps: flight.gps, commands: commands.predictions }
  - id: lstm
    op: predict.lstm
    params: { model_file: ../../models/delivery_hex/lstm.json, gps: consumer, input_delay_ms: 10 }
    inputs: { speeds: speed.estimates, gps: flight.gps, commands: commands.predictions }
  - id: kf
    op: fuse.kf_const_velocity
    params: { gps: consumer }
    inputs: { gps: flight.gps }
  - id: error
    op: metrics.position_error
    inputs: { reference: flight.truth, a: flight.gps, b: kf.positions, c: ekf.positions, d: lstm.positions }
  - { id: errors, op: sink.table, params: { name: position_errors }, inputs: { rows: error.errors } }
  - { id: summary, op: sink.table, params: { name: position_summary }, inputs: { rows: error.summary } }
cases:
  rain_none: {}
  rain_slight: { cam.rain: slight }
  rain_moderate: { cam.rain: moderate }
  rain_severe: { cam.rain: severe }
