#!/bin/bash
# Builds a pre-motion library as a Slurm array job: array task K of N builds shard K/N of the spec
# into its own directory (`jump-library build --shard K/N`), and a merge job that waits for the
# whole array joins the shards (`jump-library merge`). Resumable: resubmitting after a preemption or
# a timeout skips every task a shard finished (docs/library-format.md, "Builds on a cluster").
#
# Submit from the repository root, with the release binary built (cargo build --release -p
# jump-library) on a filesystem the compute nodes share:
#
#   N=16 SPEC=library/paper.yaml OUT=out/library-paper \
#     sbatch --array=1-16 scripts/slurm/build-library.sbatch
#
# Environment (defaults in brackets): N the number of shards, equal to the array's size [the
# array's SLURM_ARRAY_TASK_COUNT]; SPEC the spec [library/paper.yaml]; OUT the library to write
# [out/library-<spec name>]; shards go to $OUT.shards/K-of-N; JUMP_LIBRARY the binary
# [target/release/jump-library]. Each array task uses the CPUs Slurm gives it (--cpus-per-task,
# one task planned per CPU). A spec task takes about 1-10 s of one CPU to plan and prove
# (docs/benchmarks.md): set --time for N from your spec's size.
#
#SBATCH --job-name=jump-library
#SBATCH --cpus-per-task=2
#SBATCH --time=02:00:00
#SBATCH --output=jump-library-%A_%a.log
set -euo pipefail

SPEC=${SPEC:-library/paper.yaml}
N=${N:-${SLURM_ARRAY_TASK_COUNT:?run as an array job (sbatch --array=1-N), or set N}}
OUT=${OUT:-out/library-$(basename "$SPEC" .yaml)}
JUMP_LIBRARY=${JUMP_LIBRARY:-target/release/jump-library}
SHARDS="$OUT.shards"

if [[ "${1:-}" == "--merge" ]]; then
  dirs=()
  for k in $(seq 1 "$N"); do dirs+=("$SHARDS/$k-of-$N"); done
  exec "$JUMP_LIBRARY" merge --out "$OUT" "${dirs[@]}"
fi

K=${SLURM_ARRAY_TASK_ID:?run as an array job: sbatch --array=1-N}
mkdir -p "$SHARDS"
"$JUMP_LIBRARY" build --spec "$SPEC" --shard "$K/$N" --out "$SHARDS/$K-of-$N" \
  --threads "${SLURM_CPUS_PER_TASK:-1}"

# The first array task to start queues the merge behind the whole array (afterok: it runs only
# if every shard finished).
if [[ "$K" == "${SLURM_ARRAY_TASK_MIN:-1}" && -n "${SLURM_ARRAY_JOB_ID:-}" ]]; then
  sbatch --dependency="afterok:$SLURM_ARRAY_JOB_ID" --job-name=jump-library-merge \
    --cpus-per-task=1 --time=00:30:00 --output="jump-library-merge-%j.log" \
    --export="ALL,N=$N,SPEC=$SPEC,OUT=$OUT,JUMP_LIBRARY=$JUMP_LIBRARY" \
    "$0" --merge
fi
