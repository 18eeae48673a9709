#!/usr/bin/env bash
# One shard of `eventpro paper-figures`, its index taken from the scheduler: Slurm's job
# array (SLURM_ARRAY_TASK_ID of SLURM_ARRAY_TASK_COUNT) or a Kubernetes Indexed Job
# (JOB_COMPLETION_INDEX of SHARDS, which must equal the Job's `completions`).
#
# Environment (all optional but the index):
#   SHARDS       number of shards (required on Kubernetes; on Slurm the array's size)
#   PROFILE      quick | full | paper (default paper)
#   EXPERIMENTS  graph files (default experiments/paper)
#   OUT          output root; this shard writes OUT/shard-I-of-N (default reports/out-PROFILE)
#   JOBS         trials run at once (default: one per core)
#   EVENTPRO     the binary (default: eventpro on PATH, else target/release/eventpro)
set -euo pipefail

profile=${PROFILE:-paper}
out=${OUT:-reports/out-$profile}
if [[ -n ${SLURM_ARRAY_TASK_ID:-} ]]; then
    index=$SLURM_ARRAY_TASK_ID
    count=${SHARDS:-${SLURM_ARRAY_TASK_COUNT:?}}
    # Shard I must be array task I: the array has to be 0-(N-1).
    if [[ ${SLURM_ARRAY_TASK_MIN:-0} != 0 || ${SLURM_ARRAY_TASK_MAX:-$((count - 1))} != $((count - 1)) ]]; then
        echo "run-shard: the job array must be --array=0-$((count - 1)) (found ${SLURM_ARRAY_TASK_MIN}-${SLURM_ARRAY_TASK_MAX})" >&2
        exit 2
    fi
elif [[ -n ${JOB_COMPLETION_INDEX:-} ]]; then
    index=$JOB_COMPLETION_INDEX
    count=${SHARDS:?set SHARDS to the number of completions of the Indexed Job}
else
    echo "run-shard: no shard index (SLURM_ARRAY_TASK_ID or JOB_COMPLETION_INDEX)" >&2
    exit 2
fi

eventpro=${EVENTPRO:-}
if [[ -z $eventpro ]]; then
    if command -v eventpro >/dev/null; then eventpro=eventpro; else eventpro=target/release/eventpro; fi
fi
args=(paper-figures --profile "$profile" --experiments "${EXPERIMENTS:-experiments/paper}"
      --shard "$index/$count" --out "$out/shard-$index-of-$count" --quiet)
if [[ -n ${JOBS:-} ]]; then args+=(--jobs "$JOBS"); fi
exec "$eventpro" "${args[@]}"
