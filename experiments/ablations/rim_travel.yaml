# Ablation (our addition to paper 3.3.1): the batcher's minimum rim travel on the drone at
# 10, 30 and 50 m (discs of 31, 10 and 6 px). Longer batches, fewer but finer estimates.
# 12 trials.
extends: ../cer/drone.yaml
name: ablation_rim_travel
sweep:
  batch.min_rim_travel_px: [0, 120, 250, 400]
  cam.distance_m: [10, 30, 50]
