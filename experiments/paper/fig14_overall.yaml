# yaml-language-server: $schema=../../schema/graph.schema.json
# Paper Fig. 14 (section 5.2.2, overall performance): EventPro's CMax against the baselines
# Ev-Tach (ICP) and EEPPR (3-D correlation) on the same simulated recordings, indoor testbed
# and outdoor hexacopter (10 m), across rotor speeds; one speed_estimates table whose
# `method` column tells the estimators apart (RMAE and latency distributions per method).
# Every estimator sees the same simulated events. Ours: the paper's filter and segmentation,
# then adaptive, sampled batches. The baselines: their own area of interest (an event-count
# heatmap and k-means, Ev-Tach's AOI step; our polarity test would cut the swept bands the
# registration needs), then 0.5 ms slices of every event.
name: fig14_overall
seed: 1
pace: max
repeats: 3
nodes:
  - id: cam
    op: sim.propeller
    # A motor under PWM control does not hold its speed exactly: +-30 RPM at 2.7 Hz (our
    # modelling choice; 2.7 Hz so no estimate time falls on a zero of the ripple), so a
    # method that averages over a long read pays for it.
    params: { scene: indoor_testbed, rpm: 3000, duration_s: 1.0, profile: { kind: ripple, amplitude_rpm: 30, freq_hz: 2.7 } }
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
    params: { blades: 2, rpm_range: [500, 12000], image_every: 0 }
    inputs: { batches: batch.batches }
  - id: aoi_filter
    op: filter.heatmap
    params: { window_us: 5000, bin_px: 5, polarity_balance: 0.5 }
    inputs: { events: cam.events }
  - id: aoi
    op: segment.kmeans
    params: { propellers: 1 }
    inputs: { events: aoi_filter.events }
  - id: slices
    op: batch.adaptive
    params: { mode: fixed_time, batch_us: 500, sample_events: 0 }
    inputs: { events: aoi.propeller_events }
  - id: evtach
    op: baseline.evtach
    params: { blades: 2 }
    inputs: { batches: slices.batches }
  - id: eeppr
    op: baseline.eeppr
    params: { blades: 2, read_us: 500000 }
    inputs: { batches: slices.batches }
  - id: all
    op: speed.merge
    inputs: { a: speed.estimates, b: evtach.estimates, c: eeppr.estimates }
  - id: score
    op: metrics.speed_error
    inputs: { estimates: all.estimates, truth: cam.truth }
  - id: table
    op: sink.table
    params: { name: speed_estimates }
    inputs: { rows: score.rows }
sweep:
  cam.rpm: [1500, 3000, 6000, 9000]
cases:
  indoor: { cam.scene: indoor_testbed, seg.propellers: 1, aoi.propellers: 1 }
  outdoor:
    cam.scene: drone
    cam.distance_m: 10
    seg.propellers: 6
    aoi.propellers: 6
    filter.polarity_balance: 0.5
    batch.min_rim_travel_px: 400
    batch.max_bundles: 40
    batch.sample_events: 1000
