# yaml-language-server: $schema=../../schema/graph.schema.json
# Count Every Rotation on a simulated hexacopter at 10 m (paper section 3; section 5.2 outdoor):
# heatmap filter -> k-means segmentation -> adaptive batches -> CMax speed -> error vs truth.
name: cer_drone
seed: 7
pace: max
nodes:
  - id: cam
    op: sim.propeller
    params: { scene: drone, distance_m: 10, rpm: 3000, duration_s: 0.5 }
  - id: filter
    op: filter.heatmap
    # The polarity test drops rim cells of 31-px discs unevenly and pulls the rotor centre
    # ~0.7 px off (RMAE 0.36 % with it, 0.18 % without, seed 7); the count test still
    # removes the background noise k-means cannot tolerate.
    params: { window_us: 5000, bin_px: 5, polarity_balance: 0.5 }
    inputs: { events: cam.events }
  - id: seg
    op: segment.kmeans
    params: { propellers: 6 }
    inputs: { events: filter.events }
  - id: batch
    op: batch.adaptive
    # Small discs need batches spanning more rotation than the λ test keeps: a 400 px rim
    # travel is 2 turns at 10 m (31 px discs), 10 turns at 50 m (6 px). Shorter is faster
    # but coarser: experiments/ablations/rim_travel.yaml measures the trade-off.
    # Sampled events: 1500 (the default) meet RMAE <= 0.3 % in all 48 of
    # drone_conditions.yaml's trials (seeds 3, 7, 11; worst 0.20 %, seed 7) at 0.93 ms median
    # CPU per estimate; 1000 meet it too (seed 7) at 0.85 ms, with less margin.
    params: { min_rim_travel_px: 400, max_bundles: 40 }
    inputs: { events: seg.propeller_events }
  - id: speed
    op: cmax.rotation
    params: { blades: 2, rpm_range: [500, 12000] }
    inputs: { batches: batch.batches }
  - id: score
    op: metrics.speed_error
    inputs: { estimates: speed.estimates, truth: cam.truth }
  - id: table
    op: sink.table
    params: { name: speed_estimates }
    inputs: { rows: score.rows }
  - id: viz
    op: sink.rerun
    params: { frame_us: 5000, max_frames: 40 }
    inputs: { events: cam.events, truth: cam.truth, segments: seg.propeller_events, estimates: speed.estimates, images: speed.images }
