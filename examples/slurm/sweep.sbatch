#!/bin/bash
# A sweep as a Slurm job array: each array task runs one slice of the grid and writes one
# Parquet file; a last job merges them into the table one `airloop sweep` would write.
#
#   mkdir -p results logs
#   jid=$(sbatch --parsable examples/slurm/sweep.sbatch)
#   sbatch --dependency=afterok:$jid --wrap "airloop merge results/*.parquet -o sweep.csv"
#
# The array must be numbered from 1 (--array=1-N): `airloop sweep` reads its slice from
# SLURM_ARRAY_TASK_ID (I) and SLURM_ARRAY_TASK_COUNT (N), and refuses ID 0 instead of
# shifting it. Every task must run the same command (system, points, mechanisms, duration,
# limits): the grid's identity is stored in each file and `merge` refuses files of another
# grid, a slice given twice and a missing one, naming the file or the slice. A failed task
# can be rerun alone (sbatch --array=K examples/slurm/sweep.sbatch); its file is replaced
# whole (written to a temporary name and renamed).
#
#SBATCH --job-name=airloop-sweep
#SBATCH --array=1-8
#SBATCH --cpus-per-task=4
#SBATCH --mem-per-cpu=500M
#SBATCH --time=00:30:00
#SBATCH --output=logs/sweep-%A_%a.out

set -euo pipefail

# Slices are round-robin over the grid's order (run k goes to slice k mod N + 1), so each task
# gets a like mix of mechanisms and pressures; within a task the runs use its CPUs.
airloop sweep double_bellows \
    --p-high 50kPa..100kPa:5kPa \
    --dp 5kPa,10kPa,15kPa \
    --mechanism dido,iear \
    --duration 60s \
    --jobs "${SLURM_CPUS_PER_TASK:-1}" \
    --out "results/sweep-${SLURM_ARRAY_TASK_ID}.parquet"
