# D-optimality: goal + w_logdet log det(S) + control, S = Sigma_T (over: state) or the robots'
# pose block (over: poses); activeslam/planning/costs.py. Gradient optimizers: yes (Cholesky form).
_target_: activeslam.planning.costs.LogDet
over: state           # state | poses
w_logdet: 0.0167      # the rule of docs/costs.md (the trace's, studies/paper/weights.py): a uniform
                      # relative shrink of Sigma_T is worth as much here as in terminal_trace at
                      # single_robot's initial plan: w_trace trace_init / dim(S) = 0.25 / 15
                      # = 0.0167 (3 significant digits). over=poses: 0.25 / 3 = 0.0833.
control_weight: 0.633 # = terminal_trace's (the criteria differ in the uncertainty term only)
goal_weight: 1.0
