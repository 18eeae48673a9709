# yaml-language-server: $schema=../../schema/graph.schema.json
# Paper Fig. 16b's events point: command inference from events, end to end. The event camera
# on the landing pad watches a delivery hexacopter fly the six basic motions at Slow speed (Table 1)
# 15 m above it; Count Every Rotation estimates the rotor speeds from the events, and
# classify.commands learns the motions from those estimates. Its latency_us is end to end from
# the last event of the window's last batch: the estimator's real wall-clock latency plus
# features and prediction. `flight` flies the same flight (same seed) for its motion labels.
name: fig16_events
seed: 3
pace: max
nodes:
  - id: cam
    op: sim.propeller
    params:
      scene: drone
      duration_s: 40
      flight: &flight
        airframe: delivery_hex
        mission: motions
        speed_classes: [slow]
        episodes_per_motion: 1
        min_altitude_m: 15
        wind: { speed_mps: 1 }
        seed: 3
  - id: flight
    op: sim.flight
    params: *flight
  - id: filter
    op: filter.heatmap
    params: { window_us: 5000, bin_px: 5, polarity_balance: 0.5 }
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
  - id: estimates
    op: sink.table
    params: { name: speed_estimates }
    inputs: { rows: score.rows }
  - id: commands
    op: classify.commands
    params: { model: svm, folds: 5, window_ms: 250 }
    inputs: { speeds: speed.estimates, motions: flight.motions }
  - { id: predictions, op: sink.table, params: { name: command_predictions }, inputs: { rows: commands.predictions } }
  - { id: confusion, op: sink.table, params: { name: confusion }, inputs: { rows: commands.confusion } }
  - { id: motions, op: sink.table, params: { name: motions }, inputs: { rows: flight.motions } }
  # The drone's altitude above the camera is the distance Fig. 16b places this point at.
  - { id: truth, op: sink.table, params: { name: flight_truth }, inputs: { rows: flight.truth } }
