# yaml-language-server: $schema=../../schema/graph.schema.json
# Count Every Rotation on the simulated indoor testbed (paper section 3; section 5.2 setup):
# heatmap filter -> k-means segmentation -> adaptive batches -> CMax speed -> error vs truth.
name: cer_indoor
seed: 7
pace: max
nodes:
  - id: cam
    op: sim.propeller
    params: { scene: indoor_testbed, rpm: 3000, duration_s: 0.5 }
  - id: filter
    op: filter.heatmap
    params: { window_us: 5000, bin_px: 5 }
    inputs: { events: cam.events }
  - id: seg
    op: segment.kmeans
    params: { propellers: 1 }
    inputs: { events: filter.events }
  - id: batch
    op: batch.adaptive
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
