# Sequential convex programming: trust-region steps from convex QP subproblems (cvxpy) on the
# problem's smoothed CasADi form -- cost linearised plus a damped-BFGS quadratic model, obstacle
# clearances linearised (L1 slacks) -- each step accepted by its actual (numeric evaluate) vs
# predicted reduction. A local method from init_mean; see optimizers/scp.py.
_target_: activeslam.optimizers.scp.SequentialConvex
max_iterations: 200     # iterations (batches of subproblems); null: no limit
max_rollouts: null      # budget in rollout-equivalents: 1 per evaluated plan, 5 per gradient
                        # (casadi_tools.GRADIENT_COST; null: no limit)
max_wall_time_s: null   # seconds (null: no limit)
hessian: bfgs           # quadratic model: bfgs (scipy's damped BFGS) | exact (PSD-projected CasADi
                        # Hessian, charged m gradients) | proximal (proximal_weight * identity)
initial_radius: 1.0     # trust-region box half-width, in units of the problem's init_std
max_radius: 10.0        # largest half-width (units of init_std)
min_radius: 1.0e-4      # a start has converged when the radius falls below this
shrink: 0.25            # poor or rejected step: radius <- shrink * min(radius, |step|_inf)
grow: 2.0               # good step that reached the box: radius <- min(grow * radius, max_radius)
accept_ratio: 1.0e-3    # accept when actual / predicted reduction (of the L1 merit) >= this
shrink_below: 0.25      # shrink when the ratio is below this
grow_above: 0.75        # grow when the ratio is above this (and the step reached the box)
pred_tol: 1.0e-10       # converged when predicted reduction <= pred_tol * max(1, |cost|)
proximal_weight: 1.0    # B = proximal_weight * I (hessian: proximal only)
constraint_penalty: 1.0e4  # L1 weight of the slacks on linearised constraints (keeps QP feasible)
constraint_margin: 1.0e-3  # constraint bounds tightened by this * max(1, |bound|): a plan on a
                           # safety circle is discarded by the numeric check
solver: CLARABEL        # cvxpy QP solver (installed): CLARABEL (interior point) or OSQP (ADMM)
candidates: 4           # subproblems per iteration at radii r, grow*r, r*shrink, ... (one batch)
initial_samples: 50     # every start begins at the best of its plan and this many draws of the
                        # start distribution around it (a local method: the start picks the basin)
restarts: null          # extra starts after a start ends (optimizers/runner.py); null: until
                        # the budget is spent (SCP is local: the start picks the basin)
restart_samples: 50     # each restart: the best of this many draws from N(init_mean, init_std^2)
stall_tol: 1.0e-3       # a start ends (and the runner restarts) when its cost fell by no more
stall_patience: 5       #   than this (relative) over this many iterations
sharpness: 100.0        # sensing-range smoothing, 1/m (null: the problem's default, 10); at 100
                        # the smoothed cost matches the numeric one (docs/decisions.md)
symbol: MX              # CasADi symbol type: MX (a folded rollout stays one call) or SX
