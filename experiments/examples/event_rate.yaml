# yaml-language-server: $schema=../../schema/graph.schema.json
# Event rate: the simulated indoor testbed (one 2-blade propeller at 3000 RPM, 1 m in front of
# a simulated Prophesee EVK4 HD) through an event-rate statistic into a table, its ground
# truth into another, and event frames with the true blade outlines into a Rerun log.
# Needs no data files.
#   eventpro run experiments/examples/event_rate.yaml
#   eventpro view runs/event_rate/default
name: event_rate
description: Simulated indoor testbed at 3000 RPM — event rate, ground truth, event frames.
seed: 1
pace: max
nodes:
  - id: cam
    op: sim.propeller
    params: { scene: indoor_testbed, rpm: 3000, blades: 2, duration_s: 0.2 }
  - id: rate
    op: stats.event_rate
    params: { window_us: 1000 }
    inputs: { events: cam.events }
  - id: rates
    op: sink.table
    params: { name: event_rate }
    inputs: { rows: rate.rows }
  - id: truth
    op: sink.table
    params: { name: truth }
    inputs: { rows: cam.truth }
  - id: viz
    op: sink.rerun
    params: { frame_us: 5000 }
    inputs: { events: cam.events, truth: cam.truth }
