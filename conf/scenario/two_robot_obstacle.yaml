# Paper, section VI-B, Fig. 11: an obstacle at [-1.5, 10] with safety radius 2 that no
# trajectory may enter; targets p1* = [-7, 17] and p2* = [-4.5, 18]; horizon and V as in
# two_robot_landmarks. Sensor, noise, prior and search settings as in every scenario. Starts and
# landmarks are this scenario's own: robot 2's start arc runs into the safety circle (below).
name: two_robot_obstacle
description: "Two robots to [-7, 17] and [-4.5, 18] around an obstacle (paper Fig. 11)"
dt: 0.05
duration_s: 75        # 1500 steps at dt = 0.05 (paper)
horizon_steps: null   # derived: duration_s / dt (give it only to have it checked)
segments: 8
robots:
  # The obstacle is "in their way" (paper, Sec. VI-B): the plan the search starts from enters
  # the safety circle, so the avoidance is the planner's doing, not the layout's (issue 21; with
  # planning.obstacles=false the plans enter it: studies/paper/results/negative_controls).
  # Each robot starts on the least-turning arc to its target (the rule of single_robot.yaml):
  # path V*T = 22.5 m against a distance D, so the arc's half-angle beta solves
  # beta / sin(beta) = V*T / D; the start heading is turned by beta from the target direction
  # and initial_omega = 2 beta / T (T = 75 s) turns it back. The initial mean plan (zero
  # accelerations) is then that arc, the w_trace = 0 optimum without the obstacle, which reaches
  # the target; the side of each bow is chosen here, so no coin flip decides what it sees.
  # Robot 1 (D = 19.72 m, beta = 0.8773): heading atan2(17, -10) - beta = 2.1025 - 0.8773 =
  # 1.2253, omega +0.023394 rad/s, bowing 4.6 m to the right (east) of its segment, 1.41 m
  # outside the safety circle.
  # Robot 2 starts 3 m behind robot 1's start line, so its path is nearly as long as V*T and its
  # arc bows little: D = 21.29 m, beta = 0.5728, heading atan2(21, -3.5) - beta = 1.7359 -
  # 0.5728 = 1.1631, omega +0.015275, bowing 3.1 m to the right: it crosses the east part of the
  # circle (0.62 m inside it, noise-free). Both straight start-target lines cross it as well
  # (robot 1 passes 1.2 m from the centre, robot 2 1.6 m). Robot 2 must go round: east, toward
  # robot 1 (what the trace term rewards), or west.
  - {start: [3.0, 0.0, 1.2253], target: [-7.0, 17.0], speed: 0.3, initial_omega: 0.023394}
  - {start: [-1.0, -3.0, 1.1631], target: [-4.5, 18.0], speed: 0.3, initial_omega: 0.015275}
landmarks:
  # Every landmark is seen by the start plan (an unseen one within reach would be a cliff in the
  # cost: docs/decisions.md).
  # two early, between the start arcs: robot 1 sees them from t = 5 s, robot 2 a little later
  - [2.2, 3.0]
  - [2.2, 5.7]
  # one off robot 2's way on the left (2 m from its start arc at t = 25 s)
  - [-1.4, 4.3]
  # two just north of the circle, seen by the start arc of robot 2 as it leaves it
  - [-3.2, 12.6]
  - [-2.0, 12.5]
  # near the targets: seen late, by both robots once they are close to each other
  - [-7.0, 15.0]
  - [-3.0, 16.0]
  - [-8.5, 18.5]
  - [-6.0, 18.8]
sensing_range: 2.5        # m, as in single_robot (all scenarios share the sensor and noise)
wheel_base: 0.5           # m, the paper's alpha
wheel_noise_density: 1.1180340e-3  # m/sqrt(s), as in single_robot (0.005 m/s per step at dt 0.05)
sensor_rate: 4.0                # Hz, as in single_robot
measurement_noise_std: 0.0089443  # m per axis, as in single_robot (0.02 * sqrt(4 / 20))
prior:
  robot_pose_std: [0.01, 0.01, 0.005]   # as in single_robot
  landmark_std: 0.05                    # as in single_robot
robot_sensing: true       # robots measure each other (eqs. 25-26)
obstacles:
  - {center: [-1.5, 10.0], radius: 2.0}   # paper
# Planning keeps 0.5 m more than the safety circle, so that the noisy executions of the plan
# never enter the circle itself: robot 2 passes it about 45 s in, where its drift is ~0.13 m
# (the 75 s drift of ~0.27 m scaled by (45/75)^1.5); 0.3 m let executions come within 4 cm.
safety_margin: 0.5
min_duration: 0.5
acceleration_bounds: [-0.05, 0.05]
duration_init_std: 2.0
acceleration_init_std: 0.005     # as in single_robot
endpoint_init_std: 0.5          # m, as in single_robot
