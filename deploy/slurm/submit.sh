#!/usr/bin/env bash
# Submits the paper's evaluation to Slurm from the repository root:
#   cargo build --release && deploy/slurm/submit.sh 20
# models (once) -> job array of N shards -> report. Extra sbatch options (partition,
# account) go in SBATCH_* environment variables, e.g. SBATCH_PARTITION=cpu.
set -euo pipefail
cd "$(dirname "$0")/../.."
shards=${1:-20}
if ! [[ $shards =~ ^[1-9][0-9]*$ ]]; then
    echo "usage: deploy/slurm/submit.sh [SHARDS]  (a whole number >= 1, found '$shards')" >&2
    exit 2
fi
export PROFILE=${PROFILE:-paper} SHARDS=$shards
models=$(sbatch --parsable --export=ALL deploy/slurm/models.sbatch)
array=$(sbatch --parsable --export=ALL --dependency="afterok:$models" --array="0-$((shards - 1))" deploy/slurm/paper-figures.sbatch)
report=$(sbatch --parsable --export=ALL --dependency="afterany:$array" deploy/slurm/report.sbatch)
echo "submitted: models $models, shards $array (0-$((shards - 1))), report $report"
echo "report when done: reports/out-$PROFILE/REPORT.md"
