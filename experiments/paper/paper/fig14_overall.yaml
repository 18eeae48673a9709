# Paper profile of Fig. 14: the paper's N = 100 per condition (its RMAE averages N = 100
# experiments), seeds 1-100. Too long for one machine: run it sharded
# (`eventpro paper-figures --profile paper --shard I/N`, deploy/slurm or deploy/k8s).
extends: ../fig14_overall.yaml
repeats: 100
