# Paper, section VI-B, Figs. 2-3: two identical robots meet at p1* = p2* = [5, 14]; V, dt and
# horizon as in single_robot. The paper gives no starts or layout; ours:
name: two_robot_meet
description: "Two robots meet at [5, 14] past the single_robot landmark line (paper Figs. 2-3)"
dt: 0.05
duration_s: 50        # 1000 steps at dt = 0.05 (paper)
horizon_steps: null   # derived: duration_s / dt (give it only to have it checked)
segments: 6
robots:
  # Robot 1 as in single_robot; robot 2 starts 4 m to its right, heading at the common target
  # (atan2(14, 1) = 1.4995 rad; path 15.5 m for a 14.04 m distance, so it has room to join).
  - {start: [0.0, 0.0, 1.2278], target: [5.0, 14.0], speed: 0.31, initial_omega: 0.0}
  - {start: [4.0, 0.0, 1.4995], target: [5.0, 14.0], speed: 0.31, initial_omega: 0.0}
# The single_robot landmarks, so the two scenarios are directly comparable.
landmarks:
  - [-1.61, 3.23]
  - [-0.77, 5.58]
  - [0.07, 7.94]
  - [0.91, 10.29]
  - [1.76, 12.65]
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
