# Paper-sized right CDPR master (Cheng & Hughes): 0.68 × 0.68 × 0.9 m frame, 8 crossed cables to a 0.1 m
# platform carrying the gimbal; XL330-M077 spools (r = 8.5 mm, k_t = 0.146 N·m/A at 5 V, 1.47 A → 25.2 N).
# `cdpr workspace` shows its wrench-feasible workspace and the fixture ellipsoid (a = b = 0.175, c = 0.233 m).
name: cdpr_right
anchors:
- [0.76, 0.34, 0.9]
- [0.08, 0.34, 0.9]
- [0.08, -0.34, 0.9]
- [0.76, -0.34, 0.9]
- [0.76, 0.34, 0.0]
- [0.08, 0.34, 0.0]
- [0.08, -0.34, 0.0]
- [0.76, -0.34, 0.0]
attachments:
- [0.05, -0.05, -0.05]
- [-0.05, -0.05, -0.05]
- [-0.05, 0.05, -0.05]
- [0.05, 0.05, -0.05]
- [0.05, -0.05, 0.05]
- [-0.05, -0.05, 0.05]
- [-0.05, 0.05, 0.05]
- [0.05, 0.05, 0.05]
pose_lower: [0.08, -0.34, 0.02, -0.7, -0.7, -0.7]
pose_upper: [0.76, 0.34, 0.88, 0.7, 0.7, 0.7]
home_pose: [0.42, 0.0, 0.45, 0.0, 0.0, 0.0]
f_min: 1.0
f_max: 25.0
spool_radius: 0.0085
torque_constant: 0.146
current_limit: 1.47
mass: 0.38
com: [0.0, 0.0, -0.01]
fixture_radii: [0.175, 0.175, 0.233]
encoder_counts: 4096
tension_mode: measured
orientation_hold: [1.0, 0.03]
