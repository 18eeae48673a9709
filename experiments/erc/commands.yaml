# yaml-language-server: $schema=../../schema/graph.schema.json
# Flight-command inference (paper section 4.1, evaluated in 5.3): a delivery hexacopter flies
# the six basic motions at Moderate speed (Table 1) in 2 m/s wind; its rotor speeds are
# measured as Count Every Rotation measures them at 20 m (our measured error and update
# rate, speed.measured); an SVM classifies 100 ms windows, 5-fold cross-validated; a second
# node does the same on the true speeds (what the features can do with perfect speeds). The
# measured-speed SVM, trained on every window, is saved as models/commands_svm.json.
name: erc_commands
seed: 1
pace: max
nodes:
  - id: flight
    op: sim.flight
    params:
      airframe: delivery_hex
      mission: motions
      speed_classes: [moderate]
      episodes_per_motion: 5
      wind: { speed_mps: 2 }
  - id: measured
    op: speed.measured
    params: { distance_m: 20 }
    inputs: { speeds: flight.rotor_speeds }
  - id: commands
    op: classify.commands
    params: { model: svm, folds: 5, window_ms: 100 }
    inputs: { speeds: measured.estimates, motions: flight.motions }
  - id: predictions
    op: sink.table
    params: { name: command_predictions }
    inputs: { rows: commands.predictions }
  - id: confusion
    op: sink.table
    params: { name: confusion }
    inputs: { rows: commands.confusion }
  # The SVM trained on every window, for a later graph's `model_file`.
  - id: model
    op: sink.model
    params: { name: commands_svm }
    inputs: { model: commands.model }
  # The same classifier on the true rotor speeds.
  - id: commands_true
    op: classify.commands
    params: { model: svm, folds: 5, window_ms: 100 }
    inputs: { speeds: flight.rotor_speeds, motions: flight.motions }
  - id: confusion_true
    op: sink.table
    params: { name: confusion_true_speeds }
    inputs: { rows: commands_true.confusion }
  - id: viz
    op: sink.rerun_flight
    params: { name: commands }
    inputs: { truth: flight.truth, rotor_speeds: flight.rotor_speeds, estimates: measured.estimates, predictions: commands.predictions }
