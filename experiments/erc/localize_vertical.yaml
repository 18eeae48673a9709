# yaml-language-server: $schema=../../schema/graph.schema.json
# Localization on one simulated vertical flight (paper section 4.2): the delivery hexacopter
# climbs to 30 m at 4 m/s, hovers, lands, in 1 m/s wind with consumer GPS. Rotor speeds as
# Count Every Rotation measures them from the pad (30 m), commands inferred from them, then
# GPS alone, a constant-velocity KF, the LSTM alone and ours (EKF) scored against the truth;
# and both filters also modelling the GPS bias from the known take-off point, ours with the
# rotors' thrust driving its vertical axis and the inferred commands holding its horizontal
# velocity (our extensions).
# Needs a trained model: `eventpro train-lstm --out models/delivery_hex` (or `just models`).
# Tables: positions_ekf, position_errors, position_summary; logs/flight.rrd shows every
# track in 3-D with its error over time.
name: localize_vertical
seed: 1
pace: max
nodes:
  - id: flight
    op: sim.flight
    params: { airframe: delivery_hex, mission: vertical, altitude_m: 30, cruise_mps: 4, accel_mps2: 2, wind: { speed_mps: 1 }, gps: consumer }
  - id: measured
    op: speed.measured
    params: { distance_m: 30 }
    inputs: { speeds: flight.rotor_speeds }
  - id: commands
    op: classify.commands
    params: { model: svm, window_ms: 500 }
    inputs: { speeds: measured.estimates, motions: flight.motions }
  - id: ekf
    op: fuse.ekf
    params: { model_file: ../../models/delivery_hex/lstm.json, gps: consumer }
    inputs: { speeds: measured.estimates, gps: flight.gps, commands: commands.predictions }
  # Ours extended: the vertical axis driven by the acceleration the rotors' thrust gives (the
  # model's fit), the receiver's slowly varying bias a state, the start on the pad the drone
  # takes off from (the camera's; the missions start at the origin), and the horizontal
  # velocity held at zero while the inferred command is hover, yaw, climb or descent (σ
  # 0.05 m/s: the simulator's truth in those motions, seeds 1000-1002, not the evaluation's,
  # is 0.010 m/s rms per axis at 1 m/s wind and 0.032 at 3 m/s).
  - id: ekf_takeoff
    op: fuse.ekf
    params: { model_file: ../../models/delivery_hex/lstm.json, gps: consumer, gps_bias: model, takeoff_m: [0, 0, 0], thrust: true, hold_position_sigma_mps: 0.05, source: ekf_lstm_takeoff }
    inputs: { speeds: measured.estimates, gps: flight.gps, commands: commands.predictions }
  - id: lstm
    op: predict.lstm
    params: { model_file: ../../models/delivery_hex/lstm.json, gps: consumer }
    inputs: { speeds: measured.estimates, gps: flight.gps, commands: commands.predictions }
  - id: kf
    op: fuse.kf_const_velocity
    params: { gps: consumer }
    inputs: { gps: flight.gps }
  # The same pad and bias model without propeller information: what they give on their own.
  - id: kf_takeoff
    op: fuse.kf_const_velocity
    params: { gps: consumer, gps_bias: model, takeoff_m: [0, 0, 0], source: kf_const_velocity_takeoff }
    inputs: { gps: flight.gps }
  - id: error
    op: metrics.position_error
    inputs:
      reference: flight.truth
      a: flight.gps
      b: kf.positions
      c: ekf.positions
      d: lstm.positions
      e: kf_takeoff.positions
      f: ekf_takeoff.positions
  - { id: errors, op: sink.table, params: { name: position_errors }, inputs: { rows: error.errors } }
  - { id: summary, op: sink.table, params: { name: position_summary }, inputs: { rows: error.summary } }
  - { id: fused, op: sink.table, params: { name: positions_ekf }, inputs: { rows: ekf.positions } }
  - id: viz
    op: sink.rerun_flight
    inputs:
      truth: flight.truth
      gps: flight.gps
      rotor_speeds: flight.rotor_speeds
      positions: ekf.positions
      positions_b: kf.positions
      positions_c: lstm.positions
      errors: error.errors
