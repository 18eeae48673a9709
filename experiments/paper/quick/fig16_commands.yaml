# Quick profile of Fig. 16 (CI smoke test): three episodes per motion, 3 folds.
extends: ../fig16_commands.yaml
set: { flight.episodes_per_motion: 3, svm.tune_svm: false, svm.folds: 3, tree.folds: 3, knn.folds: 3, nb.folds: 3 }
cases:
  distance_10: { measured.distance_m: 10 }
  distance_60: { measured.distance_m: 60 }
  class_fast: { flight.speed_classes: [fast] }
  steady_10: { measured.distance_m: 10, svm.span: steady, tree.span: steady, knn.span: steady, nb.span: steady }
  body_10: { measured.distance_m: 10, svm.span: steady, tree.span: steady, knn.span: steady, nb.span: steady, svm.signals: body, tree.signals: body, knn.signals: body, nb.signals: body, svm.airframe: delivery_hex, tree.airframe: delivery_hex, knn.airframe: delivery_hex, nb.airframe: delivery_hex, svm.statistics: [mean, std], tree.statistics: [mean, std], knn.statistics: [mean, std], nb.statistics: [mean, std] }
  body_history_10: { measured.distance_m: 10, svm.span: steady, tree.span: steady, knn.span: steady, nb.span: steady, svm.signals: body, tree.signals: body, knn.signals: body, nb.signals: body, svm.airframe: delivery_hex, tree.airframe: delivery_hex, knn.airframe: delivery_hex, nb.airframe: delivery_hex, svm.statistics: [mean, std], tree.statistics: [mean, std], knn.statistics: [mean, std], nb.statistics: [mean, std], svm.history_ms: [2000], svm.folds_by: segment, tree.history_ms: [2000], tree.folds_by: segment, knn.history_ms: [2000], knn.folds_by: segment, nb.history_ms: [2000], nb.folds_by: segment, svm.window_ms: 1000, svm.hop_ms: 500, tree.window_ms: 1000, tree.hop_ms: 500, knn.window_ms: 1000, knn.hop_ms: 500, nb.window_ms: 1000, nb.hop_ms: 500 }
