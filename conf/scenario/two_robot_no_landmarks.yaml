# Paper, section VI-B, Figs. 4-7: targets p1* = [15, 0] and p2* = [13, 8], no landmarks; V, dt and
# horizon as in single_robot. With w_trace > 0 the planner keeps the robots within sensing range
# of each other for longer (Fig. 7) than with w_trace = 0 (Fig. 6). Our starts:
name: two_robot_no_landmarks
description: "Two robots to [15, 0] and [13, 8] without landmarks (paper Figs. 4-7)"
dt: 0.05
duration_s: 50        # 1000 steps at dt = 0.05 (paper)
horizon_steps: null   # derived: duration_s / dt (give it only to have it checked)
segments: 6
robots:
  # Rule: the robots start side by side, 2 m apart (inside the 2.5 m sensing range), with
  # PARALLEL headings, each on its least-turning arc to its target (the rule of
  # single_robot.yaml: an arc of length V*T = 15.5 m from the start heading). The targets are
  # 8.25 m apart on the baseline T2 - T1 = (-2, 8); the common heading is perpendicular to it,
  # h = atan2(2, 8) = 0.2450 rad, and the layout is symmetric about the line along h through the
  # targets' midpoint (14, 4): robot 1 (right) turns right by 2 beta, robot 2 (left) left by 2 beta.
  # Symmetry gives each robot the same chord c and half-angle beta: lateral offset of each
  # target from its start (8.25 - 2) / 2 = 3.123 m, along-h distance X, c = hypot(X, 3.123),
  # beta = atan2(3.123, X), and c beta / sin(beta) = V*T fixes X = 15.072 m, beta = 0.2043 rad.
  # Starts: (14, 4) - X (cos h, sin h) -+ 1 m (-sin h, cos h); initial_omega = -+ 2 beta / T
  # = -+ 0.008173 rad/s, so the initial mean plan is the least-turning goal-reaching plan.
  # Why: the arcs separate quadratically (r = V T / (2 beta) = 37.9 m each): the w_trace = 0
  # plans keep sight for the first ~14 s (28% of the sensing steps) and then lose it for good.
  # Staying together longer is a different plan (split later, turn harder; it costs path length,
  # i.e. some goal error), which only the trace term pays: kept in sight, two robots without
  # landmarks end with ~10x less uncertainty (a 50 s parallel drive: trace 0.0086 against
  # 0.093 apart), so the trace-optimal plan splits later (paper Fig. 7 against Fig. 6).
  - {start: [-0.3797, -0.6257, 0.2450], target: [15.0, 0.0], speed: 0.31, initial_omega: -0.008173}
  - {start: [-0.8647, 1.3146, 0.2450], target: [13.0, 8.0], speed: 0.31, initial_omega: 0.008173}
landmarks: []
sensing_range: 2.5        # m, as in single_robot (all scenarios share the sensor and noise)
wheel_base: 0.5           # m, the paper's alpha
wheel_noise_density: 1.1180340e-3  # m/sqrt(s), as in single_robot (0.005 m/s per step at dt 0.05)
sensor_rate: 4.0                # Hz, as in single_robot
measurement_noise_std: 0.0089443  # m per axis, as in single_robot (0.02 * sqrt(4 / 20))
prior:
  robot_pose_std: [0.01, 0.01, 0.005]   # as in single_robot
  landmark_std: 0.05                    # as in single_robot
robot_sensing: true       # robots measure each other (eqs. 25-26)
obstacles: []
safety_margin: 0.0
min_duration: 0.5
acceleration_bounds: [-0.05, 0.05]
duration_init_std: 2.0
acceleration_init_std: 0.005     # as in single_robot
endpoint_init_std: 0.5          # m, as in single_robot
