# E-optimality: goal + w_maxeig lambda_max(S) + control, S = Sigma_T (over: state) or the
# robots' pose block (over: poses); activeslam/planning/costs.py. No symbolic form (lambda_max is not
# differentiable where eigenvalues cross): casadi and scp refuse it; cem, pi2, random run it.
_target_: activeslam.planning.costs.MaxEigenvalue
over: state           # state | poses
w_maxeig: 59.1        # the rule of docs/costs.md (the trace's, studies/paper/weights.py): a uniform
                      # relative shrink of Sigma_T is worth as much here as in terminal_trace at
                      # single_robot's initial plan: w_trace trace_init / lambda_max = 0.25 /
                      # 0.004233 = 59.1 (3 significant digits). over=poses: 124.
control_weight: 0.633 # = terminal_trace's (the criteria differ in the uncertainty term only)
goal_weight: 1.0
