# E-optimality: goal + w_maxeig lambda_max(S) + control, S = Sigma_T (over: state) or the
# robots' pose block (over: poses); activeslam/costs.py. No symbolic form (lambda_max is not
# differentiable where eigenvalues cross): casadi and scp refuse it; cem, pi2, random run it.
_target_: activeslam.costs.MaxEigenvalue
over: state           # state | poses
w_maxeig: 7.0e5       # rule (docs/costs.md): a uniform relative shrink of Sigma_T changes this
                      # term as much as w_trace trace(Sigma_T), w_trace = 1e5, at the single_robot
                      # init-mean plan: w_trace trace / lambda_max = 1e5 * 0.0298 / 0.00436 = 6.8e5.
                      # With over=poses the same rule gives 1e5 * 0.0298 / 0.00204 = 1.5e6.
control_weight: 10.0  # as in terminal_trace
goal_weight: 1.0
