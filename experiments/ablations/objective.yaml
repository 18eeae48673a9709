# Ablation (paper 3.2.3): the CMax objective — r_acc + r_spa against each term alone and the
# classic variance and sum of squares. 5 trials.
extends: ../cer/indoor.yaml
name: ablation_objective
sweep:
  speed.objective: [acc_spa, acc, spa, variance, sum_of_squares]
