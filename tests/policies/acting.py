"""A trained policy acting in its env: the first actions of an episode, each finite and 16-D."""

import numpy as np


def assert_acts(agent, env, seed: int, steps: int = 2) -> None:
    """Reset env and agent on `seed`, act `steps` + 1 times; every action is 16-D and finite. Closes env."""
    obs, _ = env.reset(seed=seed)
    agent.reset(seed)
    actions = [agent.act(obs)]
    for _ in range(steps):
        obs, *_ = env.step(actions[-1])
        actions.append(agent.act(obs))
    env.close()
    assert all(a.shape == (16,) and np.all(np.isfinite(a)) for a in actions)
