#!/usr/bin/env bash
# Merge a sharded grid once every shard succeeded (queued by `submit` with
# --dependency=afterok on the array): merge.sbatch GRID_DIR OUT_DIR
#SBATCH --job-name=crosswalk-merge
#SBATCH --cpus-per-task=1
#SBATCH --ntasks=1
set -euo pipefail
exec "${CROSSWALK:-crosswalk}" merge "$1" --out-dir "$2"
