#!/usr/bin/env bash
# The merge of the shards that examples/cluster/sweep.sbatch wrote (run it after them:
# sbatch --dependency=afterok:JOBID). It refuses (exit 2, naming which) a missing shard,
# a shard of another sweep or a shard given twice; PARTIAL=1 merges what is there.
#SBATCH --job-name=hilbench-merge
#SBATCH --cpus-per-task=1
#SBATCH --time=00:10:00
#SBATCH --output=hilbench-merge-%j.log
set -euo pipefail
HILBENCH=${HILBENCH:-hilbench}
RESULTS=${RESULTS:-$HOME/hilbench-results/sweep}
exec "$HILBENCH" sweep merge "$RESULTS"/shard-* --out "$RESULTS/merged" ${PARTIAL:+--partial}
