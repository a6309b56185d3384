# Sequential convex programming: trust-region steps from convex QP subproblems (cvxpy), the
# cost linearised with a damped-BFGS quadratic model, obstacle constraints linearised; steps
# accepted by actual (numeric evaluate) vs predicted reduction. See optimizers/scp.py.
_target_: optimizers.scp.SequentialConvex
max_iterations: 200     # subproblems solved (null: no limit)
max_rollouts: null      # budget in rollout-equivalents: 1 per evaluated plan, gradient_cost per
                        # gradient sweep (null: no limit); set it for equal-compute comparisons
max_wall_time_s: null   # seconds (null: no limit)
hessian: bfgs           # quadratic model: bfgs (damped BFGS) | exact (PSD-projected CasADi
                        # Hessian, charged m gradients) | proximal (proximal_weight * identity)
initial_radius: 1.0     # trust-region box half-width, in units of the problem's init_std
max_radius: 10.0        # largest half-width (units of init_std)
min_radius: 1.0e-6      # a start has converged when the radius falls below this
shrink: 0.25            # poor or rejected step: radius <- shrink * min(radius, |step|_inf)
grow: 2.0               # good step that reached the box: radius <- min(grow * radius, max_radius)
accept_ratio: 1.0e-3    # accept when actual / predicted reduction >= this
shrink_below: 0.25      # shrink when the ratio is below this
grow_above: 0.75        # grow when the ratio is above this (and the step reached the box)
pred_tol: 1.0e-10       # converged when predicted reduction <= pred_tol * max(1, |cost|)
proximal_weight: 1.0    # B = proximal_weight * I (hessian: proximal only)
constraint_penalty: 1.0e4  # L1 weight of the slacks on linearised constraints (keeps QP feasible)
solver: CLARABEL        # cvxpy QP solver: CLARABEL (interior point) or OSQP (ADMM), installed ones
restarts: 0             # extra starts from N(init_mean, init_std^2) after a start converges
sharpness: null         # smoothing of the symbolic form's sensing range (null: problem default)
symbol: MX              # CasADi symbol type: MX (keeps a folded rollout one call) or SX (scalar graph)
gradient_cost: 3        # rollout-equivalents charged per gradient sweep
