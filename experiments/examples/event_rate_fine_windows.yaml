# An ablation in three lines: the event-rate example with 250 us windows and a shorter run.
extends: event_rate.yaml
name: event_rate_fine_windows
set: { rate.window_us: 250, duration_s: 0.02 }
