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
  # Start 2 m apart (inside the 2.5 m sensing range), each heading turned AWAY from the other by
  # the half-angle beta of the circular arc of length V*T = 15.5 m to its target
  # (beta / sin(beta) = V*T / distance): robot 1, 15.00 m to go, beta = 0.4421 rad to the right
  # (heading 0 - 0.4421); robot 2, 14.32 m to go, beta = 0.6844 rad to the left (heading
  # atan2(6, 13) + 0.6844 = 0.4324 + 0.6844 = 1.1168). The least-turning (w_trace = 0) plans are
  # these arcs, which bow apart (1.69 m south, 2.55 m north-west) and lose sight within a few
  # metres; with the start headings at the targets they could bow either way, towards or away
  # from each other, at equal cost. Keeping sight costs turning towards each other first, which
  # only the trace term pays (Fig. 7 against Fig. 6). Each robot starts on its arc
  # (initial_omega = 2 beta / T: +0.017684 and -0.027376 rad/s), so the initial mean plan is the
  # least-turning goal-reaching plan (see single_robot.yaml).
  - {start: [0.0, 0.0, -0.4421], target: [15.0, 0.0], speed: 0.31, initial_omega: 0.017684}
  - {start: [0.0, 2.0, 1.1168], target: [13.0, 8.0], speed: 0.31, initial_omega: -0.027376}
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
endpoint_init_std: 0.5          # m, the weight rule's D_REF: the samplers' start distribution is shaped so
                                 # that no direction moves an end point by more (first order;
                                 # Scenario.initial_covariance; the same rule for every scenario)
