# D-optimality: goal + w_logdet log det(S) + control, S = Sigma_T (over: state) or the robots'
# pose block (over: poses); activeslam/costs.py. Gradient optimizers: yes (Cholesky form).
_target_: activeslam.costs.LogDet
over: state           # state | poses
w_logdet: 200.0       # rule (docs/costs.md): the weight at which a uniform relative shrink of
                      # Sigma_T changes this term as much as it changes w_trace trace(Sigma_T),
                      # w_trace = 1e5, at the single_robot init-mean plan (the paper's Fig. 1
                      # setting): w_trace trace(Sigma_T) / dim(S) = 1e5 * 0.0298 / 15 = 199 -> 200.
                      # With over=poses the same rule gives 1e5 * 0.0298 / 3 = 994: set 1000.
control_weight: 10.0  # as in terminal_trace
goal_weight: 1.0
