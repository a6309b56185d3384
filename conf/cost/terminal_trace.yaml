# The paper's cost (section VI-A): sum_r ||p*_r - p_r(T)||^2 + w_trace trace(Sigma_T) + 1/2 R omega^2 dt
# The weights follow the rule of studies/paper/weights.py (its docstring): each is worth a goal
# error of D_REF = 0.5 m (not the paper's w_Sigma = 1e5, which suits its unstated noise levels:
# docs/decisions.md). The values below are the rule's for the default scenario (single_robot);
# each conf/experiment preset sets its own scenario's values.
_target_: activeslam.planning.costs.TerminalTrace
w_trace: 8.25         # D_REF^2 / trace_init(single_robot) = 0.25 / 0.0303
control_weight: 0.633 # R = 2 D_REF^2 T / (2 pi)^2, T = 50 s: a full turn over T costs D_REF^2
goal_weight: 1.0
