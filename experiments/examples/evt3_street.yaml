# yaml-language-server: $schema=../../schema/graph.schema.json
# A vectorised EVT 3.0 recording (street scene, 8.8 ms), 100 us event-rate windows.
name: evt3_street
seed: 1
nodes:
  - id: cam
    op: source.file
    params: { path: ../../../shared/data/prophesee/street_gen41_evt3.raw }
  - id: rate
    op: stats.event_rate
    params: { window_us: 100 }
    inputs: { events: cam.events }
  - id: rates
    op: sink.table
    params: { name: event_rate }
    inputs: { rows: rate.rows }
  - id: viz
    op: sink.rerun
    params: { frame_us: 1000 }
    inputs: { events: cam.events }
