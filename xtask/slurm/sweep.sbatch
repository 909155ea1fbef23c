#!/usr/bin/env bash
# A hertzchain sweep as a Slurm job array: one array task per shard.
#
#   sbatch --array=0-3 xtask/slurm/sweep.sbatch OUT_PREFIX [sweep flags...]
#
# Task K of an array of M runs `hertzchain sweep --shard K/M --out OUT_PREFIX.K`
# with the given flags; re-submitting resumes each shard from its checkpoint.
# Afterwards: hertzchain merge OUT_PREFIX.0 … OUT_PREFIX.(M-1) --out DIR
#SBATCH --job-name=hertzchain-sweep
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
#SBATCH --output=%x-%A_%a.out
set -euo pipefail
prefix="$1"; shift
k="${SLURM_ARRAY_TASK_ID:?run this script with sbatch --array}"
m="${SLURM_ARRAY_TASK_COUNT:?run this script with sbatch --array}"
bin="${HERTZCHAIN_BIN:-hertzchain}"
resume=()
[ -f "$prefix.$k/checkpoint.bin" ] && resume=(--resume)
exec "$bin" sweep --quiet --threads "${SLURM_CPUS_PER_TASK:-1}" --shard "$k/$m" --out "$prefix.$k" "${resume[@]}" "$@"
