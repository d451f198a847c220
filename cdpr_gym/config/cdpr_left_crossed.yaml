# The seed's crossed layout (left hand), kept as an alternative to the default: 0.68 × 0.68 × 0.9 m frame, 8 crossed
# cables to a 0.1 m cube platform carrying the gimbal. Moment authority at zero orientation, but negative
# tension-induced rotational stiffness (−5.9, −1.3, −0.36 N·m/rad at home): it needs the core's 'measured' tension
# mode with the active orientation hold below and ~1 ms from encoder reading to tension (README, "Why it stays
# upright"). Select it with `cdpr experts --geometry crossed`.
name: cdpr_left_crossed
anchors:
- [-0.08, 0.34, 0.9]
- [-0.76, 0.34, 0.9]
- [-0.76, -0.34, 0.9]
- [-0.08, -0.34, 0.9]
- [-0.08, 0.34, 0.0]
- [-0.76, 0.34, 0.0]
- [-0.76, -0.34, 0.0]
- [-0.08, -0.34, 0.0]
attachments:
- [0.05, -0.05, -0.05]
- [-0.05, -0.05, -0.05]
- [-0.05, 0.05, -0.05]
- [0.05, 0.05, -0.05]
- [0.05, -0.05, 0.05]
- [-0.05, -0.05, 0.05]
- [-0.05, 0.05, 0.05]
- [0.05, 0.05, 0.05]
pose_lower: [-0.76, -0.34, 0.02, -0.7, -0.7, -0.7]
pose_upper: [-0.08, 0.34, 0.88, 0.7, 0.7, 0.7]
home_pose: [-0.42, 0.0, 0.45, 0.0, 0.0, 0.0]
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
