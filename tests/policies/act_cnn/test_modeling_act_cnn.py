"""act_cnn: the random shift, the side-by-side camera encoder, the config's checks, and a tiny end-to-end run (two
cameras + state: a couple of training steps, then the checkpoint acts in the env through PolicyAgent)."""

from __future__ import annotations

import gymnasium as gym
import pytest
import torch
import torch.nn.functional as F  # noqa: N812

from cdpr_gym.registration import resolve_task
from policies.act_cnn.configuration_act_cnn import ACTCNNConfig
from policies.act_cnn.modeling_act_cnn import ConvEncoder, random_shift
from policies.agents import PolicyAgent
from policies.experts import make_expert
from policies.train import make_config, train
from recorder.session import RecordConfig, record
from tests.policies.acting import assert_acts


def test_random_shift_moves_each_image_by_whole_pixels_within_the_pad():
    torch.manual_seed(0)
    images = torch.rand(6, 3, 10, 12)
    out = random_shift(images, 2)
    padded = F.pad(images, (2, 2, 2, 2), mode="replicate")
    assert out.shape == images.shape
    for i in range(len(images)):
        crops = [(dy, dx) for dy in range(5) for dx in range(5)
                 if torch.equal(out[i], padded[i, :, dy:dy + 10, dx:dx + 12])]
        assert crops, f"image {i} is not a shifted crop"
    assert torch.equal(random_shift(images, 0), images)


def test_the_cameras_are_encoded_alike_and_lie_side_by_side():
    torch.manual_seed(0)
    enc = ConvEncoder((8, 16), cameras=3).eval()
    cams = [torch.rand(2, 3, 16, 20) for _ in range(3)]
    wide = enc(torch.cat(cams, dim=-1))["feature_map"]
    single = ConvEncoder((8, 16), cameras=1).eval()
    single.load_state_dict(enc.state_dict())
    each = [single(c)["feature_map"] for c in cams]
    assert wide.shape == (2, 16, 4, 15)
    torch.testing.assert_close(wide, torch.cat(each, dim=-1))


@pytest.mark.parametrize(("field", "value"), [("pretrained_backbone_weights", "ResNet18_Weights.IMAGENET1K_V1"),
                                              ("cnn_channels", (32, 12)), ("shift_pixels", -1)])
def test_a_bad_config_field_is_named(field, value):
    with pytest.raises(ValueError, match=field):
        ACTCNNConfig(**{field: value})


def test_the_cpu_image_preset_trains_act_cnn_on_cameras_and_state_and_acts(tmp_path):
    root = tmp_path / "img"
    record(RecordConfig(task="pick_place", root=root, episodes=1, master="none", cameras=("head", "left_wrist"),
                        image_size=(48, 64), max_steps=6, expert_factory=make_expert))
    cfg = make_config(root, "act", "cpu_images", steps=2, out=tmp_path / "run")
    assert cfg.policy.type == "act_cnn"
    assert list(cfg.policy.input_features) == ["observation.state", "observation.images.head",
                                               "observation.images.left_wrist"]
    result = train(root, "act", "cpu_images", steps=2, out=tmp_path / "run", batch_size=2, threads=1, workers=0)
    agent = PolicyAgent(result.checkpoint, device="cpu")
    assert agent.config.type == "act_cnn"
    kwargs = agent.env_kwargs()
    assert kwargs == {"obs_type": "pixels_agent_pos", "cameras": ("head", "left_wrist"), "image_size": (48, 64)}
    env = gym.make(resolve_task("pick_place"), **kwargs)
    agent.check_env(env)
    assert_acts(agent, env, seed=5)
