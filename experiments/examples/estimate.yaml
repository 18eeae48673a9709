# yaml-language-server: $schema=../../schema/graph.schema.json
# The graph `eventpro estimate` runs (it is built into the binary from this file, then set
# with --set-style overrides from its flags): Count Every Rotation on any readable recording,
# scored against a truth table when one is given. Copy it and edit it to change the pipeline.
# As it stands it measures the Prophesee spinner (a dot on a disc: one "blade", its axis
# fitted). What `eventpro estimate rec.raw --blades 2 --rpm-range 500:12000` runs is:
#   eventpro run experiments/examples/estimate.yaml --set cam.path=rec.raw \
#     --set speed.blades=2 --set speed.centre=disc --set 'speed.rpm_range=[500, 12000]' \
#     --set 'batch.rpm_range=[500, 12000]' ...
# with the rest of its flags' sets (the batcher's rim travel, two blades' windows, the rate
# cap): every one is listed at the end of the estimate.yaml it writes beside the run.
name: estimate
seed: 0
pace: max
nodes:
  - id: cam
    op: source.file
    params: { path: ../../../shared/data/prophesee/spinner_gen3_evt2.raw }
  # No table: no truth (set truth.path to a `<stem>.truth.parquet` as `eventpro sim` writes).
  - id: truth
    op: source.truth
  # Both polarities kept: the polarity test assumes a blade's two edges both cross a cell
  # within the window, which holds for the paper's propellers but not for what users bring
  # (a lone marker's edges are each of one polarity; a slow wheel's bar crosses a cell in
  # longer than the window). Measured in docs/decisions.md.
  # And the background test: where noise fills every cell (a dim, noisy sensor) the count
  # test's reference is the noise itself (docs/decisions.md).
  - id: filter
    op: filter.heatmap
    params: { polarity_balance: 0.5, background_sigmas: 3 }
    # A shallower queue from the file source than the graph's 64: the source decodes faster
    # than the rest, and every packet it runs ahead (queued, or taken by a consumer not yet
    # at it) is memory the kernel faults in afresh; 8 keep the filter fed (quadrotor: the
    # source's CPU 0.83 of before, docs/decisions.md, session 27).
    inputs: { events: { from: cam.events, queue: 8 } }
  - id: seg
    op: segment.kmeans
    params: { propellers: 1 }
    # As shallow from the filter, which outruns the segmentation: with 64 a 4 s hexacopter
    # held 105 windows of filtered events at once (134 MB resident; 72 MB with 8).
    inputs: { events: { from: filter.events, queue: 8 } }
  # An axis of our own (`eventpro estimate --blades 1`, `--centre fit|search|refine`): fixed 5 ms
  # batches of every event. The adaptive consistency test and the batcher's own speed warp
  # about the segmentation's centre, which is not an orbiting object's axis nor a hub the
  # events do not centre on, and density sampling favours the pixels an object lingers on:
  # on the spinner they moved the median from 1,162 to 1,196 RPM (docs/decisions.md).
  # `--centre disc` (the default from 2 blades) replaces these params with the paper's
  # adaptive, sampled batches. A deeper queue before the batcher than the graph's 64: at a
  # multirotor's warm-up its global scans hold it for tens of ms, and the segmentation, with
  # one message per propeller and window, had filled 64 and waited idle (a per-thread
  # timeline); with 256 it works ahead (0.2 s hexacopter wall 0.96, docs/decisions.md).
  - id: batch
    op: batch.adaptive
    params: { mode: fixed_time, batch_us: 5000, sample_events: 0, rpm_range: [300, 3000] }
    inputs: { events: { from: seg.propeller_events, queue: 256 } }
  # Each estimate over two turns of batches: a one-blade object's speed over part of a turn
  # carries the fitted axis's error, which cancels over whole turns (docs/decisions.md).
  # The tracked search's narrower bracket (`tracked_bracket_steps: 1`): see that param's doc.
  - id: speed
    op: cmax.rotation
    params: { blades: 1, centre: fit, rpm_range: [300, 3000], min_interval_us: 2000, min_span_turns: 2, tracked_bracket_steps: 1 }
    inputs: { batches: batch.batches }
  - id: score
    op: metrics.speed_error
    inputs: { estimates: speed.estimates, truth: truth.truth }
  - id: table
    op: sink.table
    params: { name: speed_estimates }
    inputs: { rows: score.rows }
  - id: viz
    op: sink.rerun
    inputs: { events: { from: cam.events, queue: 8 }, segments: seg.propeller_events, estimates: speed.estimates, images: speed.images, truth: truth.truth }
