# yaml-language-server: $schema=../schema/graph.schema.json
# Quickstart, the main job: Count Every Rotation (paper section 3) on the simulated indoor
# testbed (one 2-blade propeller at 3000 RPM, 1 m in front of a simulated Prophesee EVK4 HD):
# heatmap filter -> k-means segmentation -> adaptive batches -> CMax speed, scored against the
# simulator's truth. `eventpro run` prints each propeller's true and estimated speed, RMAE,
# CPU per estimate and estimates, what the sinks wrote and the run directory. Needs no data.
#   eventpro run experiments/quickstart.yaml
#   rerun runs/quickstart/default/logs/quickstart.rrd   (or: eventpro view runs/quickstart/default)
# The event-rate statistic this file once held is experiments/examples/event_rate.yaml.
name: quickstart
description: Count Every Rotation on a simulated propeller at 3000 RPM — speeds against truth, warped events.
seed: 1
pace: max
nodes:
  - id: cam
    op: sim.propeller
    params: { scene: indoor_testbed, rpm: 3000, blades: 2, duration_s: 0.3 }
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
    params: { frame_us: 5000, max_frames: 60 }
    inputs: { events: cam.events, truth: cam.truth, segments: seg.propeller_events, estimates: speed.estimates, images: speed.images }
