# PI² black-box search (Theodorou, Buchli & Schaal 2010, the paper's ref. [9]; PI^BB / PI²-CMA of
# Stulp & Sigaud 2012). Weights exp(-h (L - min L) / (max L - min L)), weighted mean update.
# Defaults measured on the conformance problems and single_robot (see optimizers/pi2.py).
_target_: optimizers.pi2.PI2
population: 30         # K samples per iteration (full adapt needs K well above the plan dimension)
h: 10.0                # eliteness: best/worst weight ratio exp(h); larger is greedier
exploration: adapt     # adapt: weighted covariance refit (PI²-CMA); decay: C <- decay * C (PI^BB)
decay: 0.93            # per-iteration factor on the covariance, exploration=decay only; tuned
                       # with population=20 h=20 patience=20 (decay is tied to the iteration count)
max_iterations: 100    # 3000 rollouts at K = 30, CE's default compute (100 x 30)
max_rollouts: null     # budget in rollouts (null: no limit); set it for equal-compute comparisons
max_wall_time_s: null
mean_smoothing: 0.9    # mu <- a mu_new + (1 - a) mu
std_smoothing: 0.3     # adapt's learning rate: C <- b C_fit + (1 - b) C (unused by decay)
std_floor: 1.0e-3      # fraction of the initial std
tol: 1.0e-3            # relative improvement of gamma (the weighted mean cost) that counts
patience: 10           # stop after this many iterations without progress (300 rollouts, as CE's 3 x 100)
covariance: full       # full or diagonal refit (adapt only; decay keeps the initial diagonal shape)
