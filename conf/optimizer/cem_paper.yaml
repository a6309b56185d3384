# The paper's plain cross-entropy (section III, eqs. 8-9; optimizers/cem.py): sort the K costs,
# gamma = L_[rho K], refit the Gaussian to the elites by maximum likelihood, stop when gamma
# shows no further improvement. No elite memory, no spread condition on the stopping rule.
_target_: activeslam.optimizers.cem.PaperCrossEntropy
population: 100        # K (the paper is silent; the project's original default)
rho: 0.1               # the paper is silent; 0.1 is the top of Botev et al.'s range (0.01-0.1)
max_iterations: 30
max_rollouts: null     # budget in rollouts (null: no limit); budget.max_rollouts overrides it
max_wall_time_s: null
mean_smoothing: 0.9    # the paper is silent on smoothing; its ref. [1] (Botev et al.) smooths the
std_smoothing: 0.5     # update as standard practice (the unsmoothed fit collapses onto a slope:
                       # it fails the conformance suite's quadratic and Rosenbrock)
std_floor: 1.0e-3      # fraction of the initial std (keeps the sampler from a zero covariance)
tol: 1.0e-3            # relative gamma improvement that counts as progress
patience: 3            # "no further improvement": read as 3 iterations without it (the paper
                       # gives no number)
converge_std_ratio: null  # the paper's rule has no spread condition
stall_on: level        # the paper watches gamma
keep_elites: 0
population_decay: 1.0
covariance: diagonal
restarts: null         # one run from init_mean, as in the paper (no multi-start)
