"""Every camera frame of a LeRobot dataset decoded once into memory (uint8), for training image policies on a
CPU: lerobot's loader decodes each sample's frames from the mp4 files (a seek and a decode per camera per sample),
which on a small encoder costs more than the optimizer step."""

from __future__ import annotations

import numpy as np


def decode_frames(dataset) -> dict:
    """{camera key: uint8 tensor (frames, C, H, W)}: row i holds frame i of `dataset.hf_dataset` (as
    `dataset[i]` would return it, times 255), each episode's frames decoded in one pass through its video."""
    import torch
    from lerobot.datasets.video_utils import decode_video_frames

    meta = dataset.meta
    table = dataset.hf_dataset.with_format(None).data.table
    episode = table.column("episode_index").to_numpy()
    stamps = table.column("timestamp").to_numpy()
    out = {}
    for key in meta.video_keys:
        frames = None
        for ep in np.unique(episode):
            rows = np.flatnonzero(episode == ep)
            start = meta.episodes[int(ep)][f"videos/{key}/from_timestamp"]
            decoded = decode_video_frames(dataset.root / meta.get_video_file_path(int(ep), key),
                                          [float(start + t) for t in stamps[rows]], dataset.tolerance_s,
                                          dataset._video_backend, return_uint8=True)
            if frames is None:
                frames = torch.empty((len(episode), *decoded.shape[1:]), dtype=torch.uint8)
            frames[torch.from_numpy(rows)] = decoded
        out[key] = frames
    return out
