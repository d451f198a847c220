# Candidate geometry 'twisted_wide' (left hand): the default frame and motors, 8 radial cables (each attachment on
# its anchor's side) to a 0.14 m platform, top corners twisted +10° and bottom -20° about z for moment
# authority. Positive tension-induced rotational stiffness: with the core's tension_mode 'nominal' and no
# orientation hold the platform stays upright passively at any loop latency; `cdpr workspace --geometry` maps it.
name: cdpr_left_twisted_wide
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
- [0.05678, 0.08109, 0.07]
- [-0.08109, 0.05678, 0.07]
- [-0.05678, -0.08109, 0.07]
- [0.08109, -0.05678, 0.07]
- [0.08972, 0.04184, -0.07]
- [-0.04184, 0.08972, -0.07]
- [-0.08972, -0.04184, -0.07]
- [0.04184, -0.08972, -0.07]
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
