"""The bimanual follower's Gymnasium envs (ids in cdpr_gym.registration): follower_env.FollowerEnv and the
tasks it runs (tasks.TASKS: pick_place, tube_sorting, handover, pen_uncap), at 50 Hz control on 1 kHz physics.

    env = gym.make("cdpr_gym/PickPlace-v0", obs_type="pixels_agent_pos", cameras=("head", "left_wrist"),
                   image_size=(480, 640), control_dt=0.02, head_tracking=True, render_mode="rgb_array")

Action Box(16, float32) = left ‖ right [x, y, z, roll, pitch, yaw, gripper, rail] (world m, XYZ Euler rad, 0 closed
.. 1 open, carriage m). Observation dict: `agent_pos` (30: per arm rail, j1..j6, gripper; then head pan, tilt; then
per arm the gripper site's x, y, z, roll, pitch, yaw in the action's frame; names in `env.unwrapped.state_names`),
`environment_state` (object poses x, y, z, qw, qx, qy, qz and zone x, y, each seen from each gripper; a task's
objects of one kind by place and label, tube_sorting's tube0..3 with their colour, `Task.kind`;
`env.unwrapped.environment_state_names`), `pixels` (camera → uint8 H×W×3). `info`: `is_success`, `contact_force`
(2, N: finger-pad normal force per gripper), `ik_error` (2, m), `follower_halted` (2, bool: the IK stopped more
than 1 cm short of the target), `stages` (the task's stage of each of its `units`: an arm, an object; stage k = its
first k `phases` done).
"""
