# E-optimality: goal + w_maxeig lambda_max(S) + control, S = Sigma_T (over: state) or the
# robots' pose block (over: poses); activeslam/planning/costs.py. No symbolic form (lambda_max
# is not differentiable where eigenvalues cross): casadi and scp refuse it; cem, pi2, random run
# it.
_target_: activeslam.planning.costs.MaxEigenvalue
over: state           # state | poses
w_maxeig: 59.1        # docs/costs.md's rule: w_trace trace_init / lambda_max = 0.25 / 0.004233 (poses: 124)
control_weight: 0.633 # = terminal_trace's (the criteria differ in the uncertainty term only)
goal_weight: 1.0
