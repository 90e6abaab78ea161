#!/bin/bash
# Data-parallel training of one teleintent model over every task of a Slurm
# allocation (docs/distributed.md). Each task is one rank; srun sets
# SLURM_PROCID / SLURM_NTASKS / SLURM_LOCALID / SLURM_NODELIST, from which
# `teleintent train` finds its rank and rank 0's host (the first node).
#
#   sbatch scripts/slurm_train.sbatch configs/models/beta_lstm.yaml [--set KEY=VALUE ...]
#
# The repository (with build/ and the data file) must be at the same path on
# every node (a shared file system); only rank 0 writes the run folder.
#SBATCH --job-name=teleintent-train
#SBATCH --nodes=2
#SBATCH --ntasks-per-node=2
#SBATCH --cpus-per-task=1
#SBATCH --time=04:00:00
#SBATCH --output=teleintent-train-%j.out
set -euo pipefail
CONFIG=${1:?usage: sbatch scripts/slurm_train.sbatch CONFIG.yaml [--set KEY=VALUE ...]}
shift
cd "${SLURM_SUBMIT_DIR:-.}"
# One port per job, so that two jobs sharing a node do not clash.
export MASTER_PORT=${MASTER_PORT:-$((20000 + SLURM_JOB_ID % 20000))}
# Threads per rank: the CPUs Slurm gave each task (one intra-op and one BLAS pool).
export TELEINTENT_RANK_THREADS=${SLURM_CPUS_PER_TASK:-1}
# Optional: the network interface Gloo should use (e.g. ib0), when the host
# name resolves to the wrong one.
# export GLOO_SOCKET_IFNAME=ib0
srun build/teleintent train -q --config "$CONFIG" --dist-timeout 600 \
  --run-dir "experiments/runs/${SLURM_JOB_NAME}-${SLURM_JOB_ID}" "$@"
