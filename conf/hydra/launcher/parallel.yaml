# Local parallel jobs through joblib (hydra-joblib-launcher), one process per job.
#   python -m activeslam -m +study=ablation hydra/launcher=parallel hydra.launcher.n_jobs=2
defaults:
  - joblib

n_jobs: 2              # jobs at once: the number of cores to use (-1: all of them). Each job runs
                       # with one BLAS / numba thread (conf/config.yaml: threads), so n_jobs cores
                       # are busy, not n_jobs x cores
