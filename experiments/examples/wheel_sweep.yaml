# yaml-language-server: $schema=../../schema/graph.schema.json
# A sweep over two AEDAT 4 wheel recordings and two window lengths: 4 trials, one run
# directory each under runs/wheel_sweep/.
name: wheel_sweep
seed: 1
nodes:
  - id: cam
    op: source.file
    params: { path: ../../../shared/data/aedat4/wheel/wheel_11_34_19_100x100.aedat4 }
  - id: rate
    op: stats.event_rate
    params: { window_us: 10000 }
    inputs: { events: cam.events }
  - id: rates
    op: sink.table
    params: { name: event_rate }
    inputs: { rows: rate.rows }
sweep:
  cam.path:
    - ../../../shared/data/aedat4/wheel/wheel_11_34_19_100x100.aedat4
    - ../../../shared/data/aedat4/wheel/wheel_11_35_19_100x100.aedat4
  rate.window_us: [5000, 20000]
