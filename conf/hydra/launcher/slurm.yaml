# Slurm through submitit (hydra-submitit-launcher): one Slurm job per sweep job.
#   python -m activeslam -m +study=ablation_full hydra/launcher=slurm \
#       hydra.launcher.partition=cpu hydra.launcher.timeout_min=120
# Every key of submitit_slurm can be overridden the same way (qos, account, array_parallelism,
# additional_parameters, ...); these are the ones a planning job needs.
defaults:
  - submitit_slurm

partition: null        # your cluster's partition (null: the cluster's default)
timeout_min: 120       # time limit per job, minutes (the full-scale single run takes a few minutes)
cpus_per_task: 1       # one core per job: a job is single-threaded (threads pinned to 1)
mem_gb: 4              # memory per job, GB (a full-scale run needs well under 1 GB)
array_parallelism: 256 # jobs of the array running at once
setup:                 # run in the sbatch script before the job: one thread per BLAS / numba
  - export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 NUMBA_NUM_THREADS=1
