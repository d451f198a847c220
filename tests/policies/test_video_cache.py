"""decode_frames: every camera frame in memory equals what lerobot's own loader returns for that frame."""

from __future__ import annotations

import torch

from policies.experts import make_expert
from policies.video_cache import decode_frames
from recorder.dataset import open_dataset
from recorder.session import RecordConfig, record


def test_the_decoded_frames_are_lerobots_frames(tmp_path):
    root = tmp_path / "img"
    record(RecordConfig(task="pick_place", root=root, episodes=2, master="none", cameras=("head", "right_wrist"),
                        image_size=(32, 40), max_steps=4, expert_factory=make_expert))
    ds = open_dataset(root)
    frames = decode_frames(ds)
    assert sorted(frames) == ["observation.images.head", "observation.images.right_wrist"]
    assert all(f.shape == (len(ds), 3, 32, 40) and f.dtype == torch.uint8 for f in frames.values())
    for i in range(len(ds)):
        item = ds[i]
        for key, f in frames.items():
            torch.testing.assert_close(f[i].float() / 255.0, item[key])
