# Paper-sized right CDPR master (Cheng & Hughes), the default: 0.68 × 0.68 × 0.9 m frame; XL330-M077 spools (r = 8.5 mm,
# k_t = 0.146 N·m/A at 5 V, 1.47 A → 25.2 N). Layout 'alternating': 8 cables to a platform carrying the gimbal,
# attachments on a 0.095 m circle at z = ±0.05 m, each on its anchor's side of the platform (radial: a tilt
# lengthens the lever of the cables that resist it, so the tension-induced rotational stiffness is positive,
# ≥ +5.4 N·m/rad over the fixture) and turned 15° off its anchor's direction, the top ones toward ±x and the bottom
# ones toward ±y, so neighbouring cables twist in opposite senses. That makes the cable lengths observe the
# orientation about as well as the crossed layout's (FK position noise gain 1.07 vs 1.23 m/m over the fixture) and
# leaves the layout mirror-symmetric, so with the handle let go the platform rests level at home. The core drives
# it in the 'nominal' tension mode (translational force at the zero orientation) with no orientation hold: the
# cables keep it upright at any loop latency (README, "Why it stays upright"). `cdpr workspace` maps it
# and the fixture ellipsoid (a = b = 0.175, c = 0.233 m) at the passive orientation. The seed's crossed layout is
# cdpr_right_crossed.yaml.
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
- [0.08227, 0.04750, 0.05]
- [-0.08227, 0.04750, 0.05]
- [-0.08227, -0.04750, 0.05]
- [0.08227, -0.04750, 0.05]
- [0.04750, 0.08227, -0.05]
- [-0.04750, 0.08227, -0.05]
- [-0.04750, -0.08227, -0.05]
- [0.04750, -0.08227, -0.05]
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
tension_mode: nominal
