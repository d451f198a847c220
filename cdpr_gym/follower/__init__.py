"""MuJoCo bimanual follower: scene assets (`scene`), the seed's task-space arm controller (DLS IK) and pan-tilt head
(`arms`), the standard arms through mink IK (`standard`, `models`, `ik`), the tasks' layout per follower (`layout`).

Nothing is imported here: `cdpr_gym.envs.tasks` reads `follower.layout` (pure numpy) without loading MuJoCo."""
