# yaml-language-server: $schema=../../schema/graph.schema.json
# Paper Fig. 16 and Table 1 (sections 4.1, 5.3): flight-command inference. A delivery
# hexacopter flies the six basic motions (Table 1 speed classes) in 2 m/s wind with per-flight
# mass and thrust variation; its rotor speeds are measured as Count Every Rotation measures
# them at the case's distance (speed.measured: our measured RMAE and update rate); four
# classifiers are cross-validated on the same windows (the SVM's C and kernel width chosen per
# training fold by an inner cross-validation, tune_svm; the quick profile skips it). Windows
# are 500 ms: our measured update rates (4-24 Hz from 60 to 10 m) leave 100 ms windows
# without two speed samples per rotor beyond 10 m (the paper's samples last ~100 ms).
# Cases: distance_<m> (Moderate speed; Fig. 16a uses distance_20, 16b/16d all distances),
# class_<slow|moderate|fast> at 20 m (Fig. 16c), and steady_<m>: the same windows over each
# episode's cruise only (span: steady; the paper does not say whether its samples include the
# acceleration and deceleration), 50 episodes per motion for 200 windows per motion as in the
# paper. body_<m>: the steady windows described by the airframe's collective and roll, pitch
# and yaw torque shares (signals: body) with their mean and std only (our extension; see
# classify.commands' signals and statistics, and docs/decisions.md); body_calm_20: the same
# without wind. body_history_<m>: the body cases with each feature's change over the last
# 2 s appended (history_ms, our extension: causal, so no added latency; 2 s is about a
# Moderate ramp, picked on seed 1 at 20 m from 1, 2, 3, 1+2+3, 1.5+3 and 2+4 s), 1 s windows
# every 0.5 s (500 ms windows hold 2-3 estimates per rotor at 50 m, where they fell short;
# 67 episodes give 201 windows per translating motion), and folds that deal whole episodes
# (folds_by: segment), so no window of a test window's own episode is in its training folds
# (its lagged window may reach into the previous episode's speeds, never its labels).
# body_history_class_<c>: those at 20 m per Table 1 speed class (Fig. 16c's second line).
# See docs/decisions.md (2026-12-18).
name: fig16_commands
seed: 1
pace: max
nodes:
  - id: flight
    op: sim.flight
    params:
      airframe: delivery_hex
      mission: motions
      speed_classes: [moderate]
      episodes_per_motion: 10
      wind: { speed_mps: 2 }
  - id: measured
    op: speed.measured
    params: { distance_m: 20 }
    inputs: { speeds: flight.rotor_speeds }
  - id: svm
    op: classify.commands
    params: { model: svm, window_ms: 500, tune_svm: true }
    inputs: { speeds: measured.estimates, motions: flight.motions }
  - id: tree
    op: classify.commands
    params: { model: tree, window_ms: 500 }
    inputs: { speeds: measured.estimates, motions: flight.motions }
  - id: knn
    op: classify.commands
    params: { model: knn, window_ms: 500 }
    inputs: { speeds: measured.estimates, motions: flight.motions }
  - id: nb
    op: classify.commands
    params: { model: nb, window_ms: 500 }
    inputs: { speeds: measured.estimates, motions: flight.motions }
  - { id: svm_predictions, op: sink.table, params: { name: command_predictions_svm }, inputs: { rows: svm.predictions } }
  - { id: svm_confusion, op: sink.table, params: { name: confusion_svm }, inputs: { rows: svm.confusion } }
  - { id: tree_confusion, op: sink.table, params: { name: confusion_tree }, inputs: { rows: tree.confusion } }
  - { id: knn_confusion, op: sink.table, params: { name: confusion_knn }, inputs: { rows: knn.confusion } }
  - { id: nb_confusion, op: sink.table, params: { name: confusion_nb }, inputs: { rows: nb.confusion } }
  - { id: motions, op: sink.table, params: { name: motions }, inputs: { rows: flight.motions } }
cases:
  distance_10: { measured.distance_m: 10 }
  distance_20: { measured.distance_m: 20 }
  distance_30: { measured.distance_m: 30 }
  distance_40: { measured.distance_m: 40 }
  distance_50: { measured.distance_m: 50 }
  distance_60: { measured.distance_m: 60 }
  class_slow: { flight.speed_classes: [slow] }
  class_moderate: { flight.speed_classes: [moderate] }
  class_fast: { flight.speed_classes: [fast] }
  steady_10: { measured.distance_m: 10, flight.episodes_per_motion: 50, svm.span: steady, tree.span: steady, knn.span: steady, nb.span: steady }
  steady_20: { measured.distance_m: 20, flight.episodes_per_motion: 50, svm.span: steady, tree.span: steady, knn.span: steady, nb.span: steady }
  steady_40: { measured.distance_m: 40, flight.episodes_per_motion: 50, svm.span: steady, tree.span: steady, knn.span: steady, nb.span: steady }
  steady_60: { measured.distance_m: 60, flight.episodes_per_motion: 50, svm.span: steady, tree.span: steady, knn.span: steady, nb.span: steady }
  body_10: { measured.distance_m: 10, flight.episodes_per_motion: 50, svm.span: steady, tree.span: steady, knn.span: steady, nb.span: steady, svm.signals: body, tree.signals: body, knn.signals: body, nb.signals: body, svm.airframe: delivery_hex, tree.airframe: delivery_hex, knn.airframe: delivery_hex, nb.airframe: delivery_hex, svm.statistics: [mean, std], tree.statistics: [mean, std], knn.statistics: [mean, std], nb.statistics: [mean, std] }
  body_20: { measured.distance_m: 20, flight.episodes_per_motion: 50, svm.span: steady, tree.span: steady, knn.span: steady, nb.span: steady, svm.signals: body, tree.signals: body, knn.signals: body, nb.signals: body, svm.airframe: delivery_hex, tree.airframe: delivery_hex, knn.airframe: delivery_hex, nb.airframe: delivery_hex, svm.statistics: [mean, std], tree.statistics: [mean, std], knn.statistics: [mean, std], nb.statistics: [mean, std] }
  body_40: { measured.distance_m: 40, flight.episodes_per_motion: 50, svm.span: steady, tree.span: steady, knn.span: steady, nb.span: steady, svm.signals: body, tree.signals: body, knn.signals: body, nb.signals: body, svm.airframe: delivery_hex, tree.airframe: delivery_hex, knn.airframe: delivery_hex, nb.airframe: delivery_hex, svm.statistics: [mean, std], tree.statistics: [mean, std], knn.statistics: [mean, std], nb.statistics: [mean, std] }
  body_50: { measured.distance_m: 50, flight.episodes_per_motion: 50, svm.span: steady, tree.span: steady, knn.span: steady, nb.span: steady, svm.signals: body, tree.signals: body, knn.signals: body, nb.signals: body, svm.airframe: delivery_hex, tree.airframe: delivery_hex, knn.airframe: delivery_hex, nb.airframe: delivery_hex, svm.statistics: [mean, std], tree.statistics: [mean, std], knn.statistics: [mean, std], nb.statistics: [mean, std] }
  body_60: { measured.distance_m: 60, flight.episodes_per_motion: 50, svm.span: steady, tree.span: steady, knn.span: steady, nb.span: steady, svm.signals: body, tree.signals: body, knn.signals: body, nb.signals: body, svm.airframe: delivery_hex, tree.airframe: delivery_hex, knn.airframe: delivery_hex, nb.airframe: delivery_hex, svm.statistics: [mean, std], tree.statistics: [mean, std], knn.statistics: [mean, std], nb.statistics: [mean, std] }
  body_history_10: { measured.distance_m: 10, flight.episodes_per_motion: 67, svm.span: steady, tree.span: steady, knn.span: steady, nb.span: steady, svm.signals: body, tree.signals: body, knn.signals: body, nb.signals: body, svm.airframe: delivery_hex, tree.airframe: delivery_hex, knn.airframe: delivery_hex, nb.airframe: delivery_hex, svm.statistics: [mean, std], tree.statistics: [mean, std], knn.statistics: [mean, std], nb.statistics: [mean, std], svm.history_ms: [2000], svm.folds_by: segment, tree.history_ms: [2000], tree.folds_by: segment, knn.history_ms: [2000], knn.folds_by: segment, nb.history_ms: [2000], nb.folds_by: segment, svm.window_ms: 1000, svm.hop_ms: 500, tree.window_ms: 1000, tree.hop_ms: 500, knn.window_ms: 1000, knn.hop_ms: 500, nb.window_ms: 1000, nb.hop_ms: 500 }
  body_history_20: { measured.distance_m: 20, flight.episodes_per_motion: 67, svm.span: steady, tree.span: steady, knn.span: steady, nb.span: steady, svm.signals: body, tree.signals: body, knn.signals: body, nb.signals: body, svm.airframe: delivery_hex, tree.airframe: delivery_hex, knn.airframe: delivery_hex, nb.airframe: delivery_hex, svm.statistics: [mean, std], tree.statistics: [mean, std], knn.statistics: [mean, std], nb.statistics: [mean, std], svm.history_ms: [2000], svm.folds_by: segment, tree.history_ms: [2000], tree.folds_by: segment, knn.history_ms: [2000], knn.folds_by: segment, nb.history_ms: [2000], nb.folds_by: segment, svm.window_ms: 1000, svm.hop_ms: 500, tree.window_ms: 1000, tree.hop_ms: 500, knn.window_ms: 1000, knn.hop_ms: 500, nb.window_ms: 1000, nb.hop_ms: 500 }
  body_history_40: { measured.distance_m: 40, flight.episodes_per_motion: 67, svm.span: steady, tree.span: steady, knn.span: steady, nb.span: steady, svm.signals: body, tree.signals: body, knn.signals: body, nb.signals: body, svm.airframe: delivery_hex, tree.airframe: delivery_hex, knn.airframe: delivery_hex, nb.airframe: delivery_hex, svm.statistics: [mean, std], tree.statistics: [mean, std], knn.statistics: [mean, std], nb.statistics: [mean, std], svm.history_ms: [2000], svm.folds_by: segment, tree.history_ms: [2000], tree.folds_by: segment, knn.history_ms: [2000], knn.folds_by: segment, nb.history_ms: [2000], nb.folds_by: segment, svm.window_ms: 1000, svm.hop_ms: 500, tree.window_ms: 1000, tree.hop_ms: 500, knn.window_ms: 1000, knn.hop_ms: 500, nb.window_ms: 1000, nb.hop_ms: 500 }
  body_history_50: { measured.distance_m: 50, flight.episodes_per_motion: 67, svm.span: steady, tree.span: steady, knn.span: steady, nb.span: steady, svm.signals: body, tree.signals: body, knn.signals: body, nb.signals: body, svm.airframe: delivery_hex, tree.airframe: delivery_hex, knn.airframe: delivery_hex, nb.airframe: delivery_hex, svm.statistics: [mean, std], tree.statistics: [mean, std], knn.statistics: [mean, std], nb.statistics: [mean, std], svm.history_ms: [2000], svm.folds_by: segment, tree.history_ms: [2000], tree.folds_by: segment, knn.history_ms: [2000], knn.folds_by: segment, nb.history_ms: [2000], nb.folds_by: segment, svm.window_ms: 1000, svm.hop_ms: 500, tree.window_ms: 1000, tree.hop_ms: 500, knn.window_ms: 1000, knn.hop_ms: 500, nb.window_ms: 1000, nb.hop_ms: 500 }
  body_history_60: { measured.distance_m: 60, flight.episodes_per_motion: 67, svm.span: steady, tree.span: steady, knn.span: steady, nb.span: steady, svm.signals: body, tree.signals: body, knn.signals: body, nb.signals: body, svm.airframe: delivery_hex, tree.airframe: delivery_hex, knn.airframe: delivery_hex, nb.airframe: delivery_hex, svm.statistics: [mean, std], tree.statistics: [mean, std], knn.statistics: [mean, std], nb.statistics: [mean, std], svm.history_ms: [2000], svm.folds_by: segment, tree.history_ms: [2000], tree.folds_by: segment, knn.history_ms: [2000], knn.folds_by: segment, nb.history_ms: [2000], nb.folds_by: segment, svm.window_ms: 1000, svm.hop_ms: 500, tree.window_ms: 1000, tree.hop_ms: 500, knn.window_ms: 1000, knn.hop_ms: 500, nb.window_ms: 1000, nb.hop_ms: 500 }
  body_history_class_slow: { measured.distance_m: 20, flight.episodes_per_motion: 67, svm.span: steady, tree.span: steady, knn.span: steady, nb.span: steady, svm.signals: body, tree.signals: body, knn.signals: body, nb.signals: body, svm.airframe: delivery_hex, tree.airframe: delivery_hex, knn.airframe: delivery_hex, nb.airframe: delivery_hex, svm.statistics: [mean, std], tree.statistics: [mean, std], knn.statistics: [mean, std], nb.statistics: [mean, std], svm.history_ms: [2000], svm.folds_by: segment, tree.history_ms: [2000], tree.folds_by: segment, knn.history_ms: [2000], knn.folds_by: segment, nb.history_ms: [2000], nb.folds_by: segment, svm.window_ms: 1000, svm.hop_ms: 500, tree.window_ms: 1000, tree.hop_ms: 500, knn.window_ms: 1000, knn.hop_ms: 500, nb.window_ms: 1000, nb.hop_ms: 500, flight.speed_classes: [slow] }
  body_history_class_moderate: { measured.distance_m: 20, flight.episodes_per_motion: 67, svm.span: steady, tree.span: steady, knn.span: steady, nb.span: steady, svm.signals: body, tree.signals: body, knn.signals: body, nb.signals: body, svm.airframe: delivery_hex, tree.airframe: delivery_hex, knn.airframe: delivery_hex, nb.airframe: delivery_hex, svm.statistics: [mean, std], tree.statistics: [mean, std], knn.statistics: [mean, std], nb.statistics: [mean, std], svm.history_ms: [2000], svm.folds_by: segment, tree.history_ms: [2000], tree.folds_by: segment, knn.history_ms: [2000], knn.folds_by: segment, nb.history_ms: [2000], nb.folds_by: segment, svm.window_ms: 1000, svm.hop_ms: 500, tree.window_ms: 1000, tree.hop_ms: 500, knn.window_ms: 1000, knn.hop_ms: 500, nb.window_ms: 1000, nb.hop_ms: 500, flight.speed_classes: [moderate] }
  body_history_class_fast: { measured.distance_m: 20, flight.episodes_per_motion: 67, svm.span: steady, tree.span: steady, knn.span: steady, nb.span: steady, svm.signals: body, tree.signals: body, knn.signals: body, nb.signals: body, svm.airframe: delivery_hex, tree.airframe: delivery_hex, knn.airframe: delivery_hex, nb.airframe: delivery_hex, svm.statistics: [mean, std], tree.statistics: [mean, std], knn.statistics: [mean, std], nb.statistics: [mean, std], svm.history_ms: [2000], svm.folds_by: segment, tree.history_ms: [2000], tree.folds_by: segment, knn.history_ms: [2000], knn.folds_by: segment, nb.history_ms: [2000], nb.folds_by: segment, svm.window_ms: 1000, svm.hop_ms: 500, tree.window_ms: 1000, tree.hop_ms: 500, knn.window_ms: 1000, knn.hop_ms: 500, nb.window_ms: 1000, nb.hop_ms: 500, flight.speed_classes: [fast] }
  body_calm_20: { measured.distance_m: 20, flight.wind: { speed_mps: 0 }, flight.episodes_per_motion: 50, svm.span: steady, tree.span: steady, knn.span: steady, nb.span: steady, svm.signals: body, tree.signals: body, knn.signals: body, nb.signals: body, svm.airframe: delivery_hex, tree.airframe: delivery_hex, knn.airframe: delivery_hex, nb.airframe: delivery_hex, svm.statistics: [mean, std], tree.statistics: [mean, std], knn.statistics: [mean, std], nb.statistics: [mean, std] }
