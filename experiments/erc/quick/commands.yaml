# Quick profile of commands.yaml (tests, CI): two episodes per motion, 3 folds.
extends: ../commands.yaml
set: { flight.episodes_per_motion: 2, commands.folds: 3, commands_true.folds: 3 }
