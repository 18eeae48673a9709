# Quick profile of fig16_events (CI smoke test): 12 s of the flight (hover, then the next
# motions), 2 folds.
extends: ../fig16_events.yaml
set: { cam.duration_s: 12, commands.folds: 2 }
