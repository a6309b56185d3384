# Paper, section VI-B, Figs. 2-3: two identical robots meet at p1* = p2* = [5, 14]; V, dt and
# horizon as in single_robot. The paper gives no starts or layout; ours:
name: two_robot_meet
description: "Two robots meet at [5, 14] past the single_robot landmark line (paper Figs. 2-3)"
dt: 0.05
duration_s: 50        # 1000 steps at dt = 0.05 (paper)
horizon_steps: null   # derived: duration_s / dt (give it only to have it checked)
segments: 6
robots:
  # Robot 1 as in single_robot (on its least-turning arc, bowing right, away from the landmark
  # line). Robot 2 starts 4 m to its right, also on its least-turning arc (the rule of
  # single_robot.yaml): D = 14.04 m, V*T = 15.5 m, beta / sin(beta) = 15.5 / 14.04,
  # beta = 0.7640; heading atan2(14, 1) - beta = 1.4995 - 0.7640 = 0.7355, initial_omega =
  # 2 beta / T = +0.030558 rad/s, bowing 2.8 m to the right (east), also away from the line.
  - {start: [0.0, 0.0, 0.7293], target: [5.0, 14.0], speed: 0.31, initial_omega: 0.01994}
  - {start: [4.0, 0.0, 0.7355], target: [5.0, 14.0], speed: 0.31, initial_omega: 0.030558}
# The single_robot landmarks, so the two scenarios are directly comparable.
landmarks:
  - [-0.07, 4.27]
  - [0.52, 5.92]
  - [1.11, 7.57]
  - [1.70, 9.22]
  - [2.29, 10.86]
  - [6.3, 15.6]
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
