# Ablation (paper 3.1.1): the heatmap filter on (defaults) against off (count_ratio 0 and
# polarity_balance 0.5 keep every event); compare with experiments/cer/indoor.yaml.
extends: ../cer/indoor.yaml
name: ablation_filter_off
set: { filter.count_ratio: 0.0, filter.polarity_balance: 0.5 }
