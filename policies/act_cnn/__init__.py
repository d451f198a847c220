"""`act_cnn`: lerobot's ACT reading its cameras through a small convolutional encoder trained from scratch, as a
lerobot policy (configuration_/modeling_/processor_ modules by lerobot's naming convention, so lerobot-train and
lerobot-eval load its checkpoints once this package is imported; `cdpr_gym.plugins` imports it)."""

from policies.act_cnn.configuration_act_cnn import ACTCNNConfig

__all__ = ["ACTCNNConfig"]
