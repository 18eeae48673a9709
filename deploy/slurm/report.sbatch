#!/usr/bin/env bash
# Merges the shards' run trees into one REPORT.md and its figures. Runs after the whole
# array (afterany: a failed shard's trials are listed in the report as missing).
#SBATCH --job-name=eventpro-report
#SBATCH --cpus-per-task=1
#SBATCH --time=01:00:00
#SBATCH --output=eventpro-report-%j.out
set -euo pipefail
profile=${PROFILE:-paper}
out=${OUT:-reports/out-$profile}
# The pattern is expanded by eventpro (and fails loudly if nothing matches).
exec "${EVENTPRO:-target/release/eventpro}" report "$out/shard-*-of-${SHARDS:?number of shards}" --out "$out"
