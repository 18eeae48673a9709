# yaml-language-server: $schema=../../schema/graph.schema.json
# The event camera watches a simulated flight (paper section 4 meets section 3): a delivery
# hexacopter hovers 1 s at 10 m above a camera on its landing pad, then pitches away at a
# Slow (Table 1) speed. Count Every Rotation must track the moving, tilting rotors; the
# score node compares its estimates with the flight's true rotor speeds (RMAE = mean
# rel_error x 100 %). `flight` also writes the flight's own tables (same flight: same seed).
name: flight_events
seed: 7
pace: max
nodes:
  - id: cam
    op: sim.propeller
    params:
      scene: drone
      duration_s: 2.5
      flight: &flight
        airframe: delivery_hex
        mission: motions
        motions: [hover, pitch]
        episodes_per_motion: 1
        shuffle: false
        speed_classes: [slow]
        hover_s: 1.0
        min_altitude_m: 10
        wind: { speed_mps: 1 }
        seed: 7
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
  - id: table
    op: sink.table
    params: { name: speed_estimates }
    inputs: { rows: score.rows }
  - id: flight_truth
    op: sink.table
    params: { name: flight_truth }
    inputs: { rows: flight.truth }
  - id: viz
    op: sink.rerun
    params: { frame_us: 5000, max_frames: 200 }
    inputs: { events: cam.events, truth: cam.truth, segments: seg.propeller_events, estimates: speed.estimates }
