#!/bin/sh
#SBATCH --job-name=iloc-floor
#SBATCH --cpus-per-task=2
#SBATCH --mem=4G
#SBATCH --time=01:00:00
#SBATCH --output=logs/%A_%a.out
set -eu
# Line K+1 of the plan is array task K.
line=$(sed -n "$((SLURM_ARRAY_TASK_ID + 1))p" "$PLAN")
exec sh -c "$line --threads $SLURM_CPUS_PER_TASK"
