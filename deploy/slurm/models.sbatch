#!/usr/bin/env bash
# Trains the trajectory models the profile needs, once, before the shards start (every shard
# reads them from the shared checkout; submit.sh makes the array wait for this job).
#SBATCH --job-name=eventpro-models
#SBATCH --cpus-per-task=2
#SBATCH --time=01:00:00
#SBATCH --output=eventpro-models-%j.out
set -euo pipefail
exec "${EVENTPRO:-target/release/eventpro}" paper-figures --profile "${PROFILE:-paper}" \
    --experiments "${EXPERIMENTS:-experiments/paper}" --models-only --quiet
