# yaml-language-server: $schema=../../schema/graph.schema.json
# Paper Fig. 18b (section 5.4): localization in rain, with the rotor speeds from Count Every
# Rotation on simulated events, so that rain degrades them as it degrades the camera. The
# event camera on the landing pad watches a delivery hexacopter fly the six basic motions at
# Slow speed from 15 m up (the flight of Fig. 16's events point: the vertical and spiral
# missions take off from the pad, where rotors a few metres above the camera fill the sensor);
# rain none / slight / moderate / severe streaks through the view. The commands are inferred
# from the same estimates; GPS alone, the constant-velocity KF, the LSTM alone and ours are
# scored against the truth, as in Fig. 17. `flight` flies the same flight (same seed) for the
# GPS fixes, labels and truth. Speeds and predicted commands reach the estimators 10 ms after
# their batch or window ends (input_delay_ms: above Count Every Rotation's measured latency
# plus features and SVM), not after their own wall-clock latency, so that the tables are the
# same run to run.
name: fig18_rain
seed: 3
pace: max
nodes:
  - id: cam
    op: sim.propeller
    params:
      scene: drone
      duration_s: 40
      rain: none
      flight: &flight
        airframe: delivery_hex
        mission: motions
        speed_classes: [slow]
        episodes_per_motion: 1
        min_altitude_m: 15
        wind: { speed_mps: 1 }
        gps: consumer
        seed: 3
  - id: flight
    op: sim.flight
    params: *flight
  # A 20 ms heatmap window (5 ms in Fig. 16's events graph): a raindrop crosses a cell once,
  # a blade four to five times in 20 ms, so the count test keeps rotors and drops rain
  # (docs/decisions.md: RMAE in severe rain 21 % at 5 ms, 0.30 % at 20 ms).
  - id: filter
    op: filter.heatmap
    params: { window_us: 20000, bin_px: 5, polarity_balance: 0.5 }
    inputs: { events: cam.events }
  - id: seg
    op: segment.kmeans
    params: { propellers: 6 }
    inputs: { events: filter.events }
  - id: batch
    op: batch.adaptive
    params: { min_rim_travel_px: 400, max_bundles: 40 }
    inputs: { events: seg.propeller_events }
  - id: speed
    op: cmax.rotation
    params: { blades: 2, rpm_range: [2000, 12000] }
    inputs: { batches: batch.batches }
  - id: score
    op: metrics.speed_error
    inputs: { estimates: speed.estimates, truth: cam.truth }
  - { id: estimates, op: sink.table, params: { name: speed_estimates }, inputs: { rows: score.rows } }
  - id: commands
    op: classify.commands
    params: { model: svm, folds: 5, window_ms: 500 }
    inputs: { speeds: speed.estimates, motions: flight.motions }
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
