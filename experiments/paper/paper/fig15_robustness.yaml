# Paper profile of Fig. 15: N = 100 per case, as the paper's RMAE (see fig14_overall.yaml).
extends: ../fig15_robustness.yaml
repeats: 100
