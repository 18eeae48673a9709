# yaml-language-server: $schema=../../schema/graph.schema.json
# Localization on a real PX4 quadrotor flight (../shared/data/flightlogs, 44 s, ESC RPM at
# ~3 Hz, DGPS at 4.5 Hz): GPS alone, the constant-velocity KF, the LSTM alone and ours (EKF with a model
# trained on the simulated quad_10in: `eventpro train-lstm quad.yaml --out models/quad_10in`
# with quad.yaml holding `airframe: quad_10in`) against PX4's own EKF2 estimate, the best
# reference the log has. Commands: out-of-fold predictions of an SVM on the log's own derived
# motion labels (1 s windows: the ESC RPM rate). The simulated airframe's speeds are not this
# one's (1,300-3,000 RPM here): the run shows how the model transfers, not a tuned result.
name: localize_real_quad
seed: 1
pace: max
nodes:
  - { id: flight, op: source.ulog, params: { path: ../../../shared/data/flightlogs/px4_fmuv3_quad_escrpm_gps_mission.ulg } }
  - id: commands
    op: classify.commands
    params: { model: svm, window_ms: 1000, folds: 3 }
    inputs: { speeds: flight.rotor_speeds, motions: flight.motions }
  - id: ekf
    op: fuse.ekf
    params: { model_file: ../../models/quad_10in/lstm.json, gps: consumer }
    inputs: { speeds: flight.rotor_speeds, gps: flight.gps, commands: commands.predictions }
  - id: lstm
    op: predict.lstm
    params: { model_file: ../../models/quad_10in/lstm.json, gps: consumer }
    inputs: { speeds: flight.rotor_speeds, gps: flight.gps, commands: commands.predictions }
  - id: kf
    op: fuse.kf_const_velocity
    params: { gps: consumer }
    inputs: { gps: flight.gps }
  - id: error
    op: metrics.position_error
    inputs: { reference: flight.truth, a: flight.gps, b: kf.positions, c: ekf.positions, d: lstm.positions }
  - { id: errors, op: sink.table, params: { name: position_errors }, inputs: { rows: error.errors } }
  - { id: summary, op: sink.table, params: { name: position_summary }, inputs: { rows: error.summary } }
