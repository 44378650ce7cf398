#!/usr/bin/env bash
# Train the experiments' baselines once, before the shards (queued by `submit
# --experiments`): train.sbatch ARGS... (the experiments arguments, with --out-dir).
#SBATCH --job-name=crosswalk-train
#SBATCH --cpus-per-task=1
#SBATCH --ntasks=1
set -euo pipefail
exec "${CROSSWALK:-crosswalk}" experiments --train-only "$@"
