#!/usr/bin/env bash
# The paper's evaluation as a job array: array task I runs shard I of N of
# `eventpro paper-figures` (deploy/run-shard.sh). N is the array's size: submit with
# --array=0-(N-1), as deploy/slurm/submit.sh does; then run report.sbatch.
#SBATCH --job-name=eventpro-paper
#SBATCH --array=0-19
#SBATCH --cpus-per-task=2
#SBATCH --time=04:00:00
#SBATCH --output=eventpro-paper-%A_%a.out
set -euo pipefail
exec deploy/run-shard.sh
