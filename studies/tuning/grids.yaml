# The grids studies/tuning/run.py searches: each sampler's own hyperparameters, a few values
# around its default (the default is always one of them, so "tuned" can equal "default").
# Only the sampler's own keys: the budget is the comparison's, the same for every sampler.
cem:
  population: [20, 30, 50]
  rho: [0.2, 0.3]
icem:
  beta: [0.0, 1.0, 2.0]
  population: [50, 100]
pi2:
  population: [20, 30, 50]
  h: [10.0, 20.0]
cmaes:
  population: [null, 24]
  sigma0: [0.5, 1.0]
