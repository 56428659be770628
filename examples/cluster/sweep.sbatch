#!/usr/bin/env bash
# One shard of a hilbench sweep per task of a Slurm job array; the merge runs after them:
#
#   jobid=$(sbatch --parsable examples/cluster/sweep.sbatch)
#   sbatch --dependency=afterok:$jobid examples/cluster/merge.sbatch
#
# hilbench takes its shard from SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT (less
# SLURM_ARRAY_TASK_MIN, so --array=1-10 works too): nothing here names it. Every task
# writes its own shard folder under RESULTS, a folder all nodes share.
#SBATCH --job-name=hilbench-sweep
#SBATCH --array=0-9
#SBATCH --cpus-per-task=2
#SBATCH --time=02:00:00
#SBATCH --output=hilbench-sweep-%A_%a.log
set -euo pipefail
HILBENCH=${HILBENCH:-hilbench}
RESULTS=${RESULTS:-$HOME/hilbench-results/sweep}
# the grid: every task must be given the same one (and the same scenario flags)
SWEEP_ARGS=${SWEEP_ARGS:---arm paper --controllers all --delay 0ms..10ms:0.5ms --jitter 0,0.5ms,1ms --loss 0,1% --seeds 20}
mkdir -p "$RESULTS"
# shellcheck disable=SC2086 # SWEEP_ARGS is a list of flags
exec "$HILBENCH" sweep $SWEEP_ARGS --engine in-process --jobs "${SLURM_CPUS_PER_TASK:-1}" \
  --out "$RESULTS/shard-$SLURM_ARRAY_TASK_ID"
