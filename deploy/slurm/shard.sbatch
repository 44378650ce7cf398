#!/usr/bin/env bash
# One shard of a crosswalk grid: a task of a Slurm job array. Submit it with `submit`
# (which also queues the merge), or by hand:
#   sbatch --array=0-9 --export=ALL,CROSSWALK_SHARDS=10 shard.sbatch batch --out-dir results/grid --scenario ... --policy ...
# The first argument is the subcommand (batch or experiments), the rest its arguments;
# the shard comes from $SLURM_ARRAY_TASK_ID and $CROSSWALK_SHARDS (set it: a resubmitted
# single task sees a count of 1), and writes OUT/shard-III-of-NNN/.
#SBATCH --job-name=crosswalk-shard
#SBATCH --cpus-per-task=1
#SBATCH --ntasks=1
set -euo pipefail
: "${CROSSWALK_SHARDS:?set CROSSWALK_SHARDS to the number of shards (the array size)}"
exec "${CROSSWALK:-crosswalk}" "$@"
