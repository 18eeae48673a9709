# Ablation (paper 3.3.2): density importance sampling to 1500 events against keeping all.
extends: ../cer/indoor.yaml
name: ablation_downsampling
sweep:
  batch.sample_events: [1500, 0]
