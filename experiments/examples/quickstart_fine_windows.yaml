# An ablation in three lines: the quickstart with 250 us windows and a shorter run.
extends: ../quickstart.yaml
name: quickstart_fine_windows
set: { rate.window_us: 250, duration_s: 0.02 }
