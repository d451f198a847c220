"""`act_cnn`'s pre/post-processors: ACT's (normalisation of state, images and action; device)."""

from __future__ import annotations

from lerobot.policies.act.processor_act import make_act_pre_post_processors


def make_act_cnn_pre_post_processors(config, dataset_stats=None):
    """ACT's processor pipelines for an ACTCNNConfig."""
    return make_act_pre_post_processors(config, dataset_stats=dataset_stats)
