# D-optimality: goal + w_logdet log det(S) + control, S = Sigma_T (over: state) or the robots'
# pose block (over: poses); activeslam/planning/costs.py. Gradient optimizers: yes (Cholesky form).
_target_: activeslam.planning.costs.LogDet
over: state           # state | poses
w_logdet: 0.0167      # docs/costs.md's rule: w_trace trace_init / dim(S) = 0.25 / 15 (poses: 0.0833)
control_weight: 0.633 # = terminal_trace's (the criteria differ in the uncertainty term only)
goal_weight: 1.0
