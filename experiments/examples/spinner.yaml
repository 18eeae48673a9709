# yaml-language-server: $schema=../../schema/graph.schema.json
# A real Prophesee recording (a dark dot on a spinning disc, 50 ms) through an
# event-rate statistic into a table, and through the Rerun sink into ON/OFF event frames.
#   eventpro run experiments/examples/spinner.yaml
#   eventpro view runs/spinner/default
name: spinner
description: Event rate and event frames of the spinner recording.
seed: 1
pace: max
nodes:
  - id: cam
    op: source.file
    params:
      path: ../../../shared/data/prophesee/spinner_gen3_evt2.raw
      packet_events: 8192
  - id: rate
    op: stats.event_rate
    params: { window_us: 1000 }
    inputs: { events: cam.events }
  - id: rates
    op: sink.table
    params: { name: event_rate }
    inputs: { rows: rate.rows }
  - id: viz
    op: sink.rerun
    params: { frame_us: 2500 }
    inputs: { events: cam.events }
