# Ablation (paper 3.3.1): adaptive batches against fixed time and fixed count. 3 trials.
extends: ../cer/indoor.yaml
name: ablation_batch_mode
sweep:
  batch.mode: [adaptive, fixed_time, fixed_count]
