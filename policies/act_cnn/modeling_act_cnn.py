"""`act_cnn`'s policy: lerobot's ACTPolicy whose model (`ACTCNN`, lerobot's ACT) reads its cameras through
`ConvEncoder` instead of the ResNet backbone, the cameras' feature maps side by side, with a random shift of the
images while training. ACT's transformer, action chunking, temporal ensembling, optimizer groups (the encoder is
`model.backbone`) and checkpoints are lerobot's."""

from __future__ import annotations

import torch
import torch.nn.functional as F  # noqa: N812
from lerobot.policies.act.modeling_act import ACT, ACTPolicy
from lerobot.utils.constants import OBS_IMAGES
from torch import Tensor, nn

from policies.act_cnn.configuration_act_cnn import ACTCNNConfig


def random_shift(images: Tensor, pad: int) -> Tensor:
    """(B, C, H, W) images, each moved by its own whole-pixel offset in ±pad along x and y, the edge pixels
    repeated into the uncovered border (DrQ's augmentation)."""
    b, _, h, w = images.shape
    padded = F.pad(images, (pad, pad, pad, pad), mode="replicate").permute(0, 2, 3, 1)
    offset = torch.randint(0, 2 * pad + 1, (b, 2), device=images.device)
    rows = torch.arange(h, device=images.device) + offset[:, :1]  # (B, H)
    cols = torch.arange(w, device=images.device) + offset[:, 1:]  # (B, W)
    batch = torch.arange(b, device=images.device)[:, None, None]
    return padded[batch, rows[:, :, None], cols[:, None, :]].permute(0, 3, 1, 2)


class ConvEncoder(nn.Module):
    """`cameras` images side by side, (B, 3, H, cameras·W) and normalised, → {"feature_map": (B, channels[-1],
    H / 2^n, cameras·W / 2^n)}: each camera through the same convolutions, their maps side by side again."""

    def __init__(self, channels: tuple[int, ...], cameras: int = 1, extra_convs: int = 0, groups: int = 8):
        super().__init__()
        self.cameras = int(cameras)
        layers: list[nn.Module] = []
        c_in = 3
        for i, c in enumerate(channels):
            k = 5 if i == 0 else 3
            layers += [nn.Conv2d(c_in, c, k, stride=2, padding=k // 2, bias=False), nn.GroupNorm(groups, c),
                       nn.ReLU(inplace=True)]
            for _ in range(extra_convs if i else 0):
                layers += [nn.Conv2d(c, c, 3, padding=1, bias=False), nn.GroupNorm(groups, c), nn.ReLU(inplace=True)]
            c_in = c
        self.net = nn.Sequential(*layers)
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")

    def forward(self, x: Tensor) -> dict[str, Tensor]:
        b, c, h, wide = x.shape
        n = self.cameras
        per_camera = x.reshape(b, c, h, n, wide // n).permute(0, 3, 1, 2, 4).reshape(b * n, c, h, wide // n)
        f = self.net(per_camera)
        _, cf, hf, wf = f.shape
        return {"feature_map": f.reshape(b, n, cf, hf, wf).permute(0, 2, 3, 1, 4).reshape(b, cf, hf, n * wf)}


class ACTCNN(ACT):
    """lerobot's ACT model with `ConvEncoder` as its backbone; the cameras enter it as one wide image."""

    def __init__(self, config: ACTCNNConfig):
        super().__init__(config)
        if config.image_features:  # replace the (untrained) ResNet that ACT built
            self.backbone = ConvEncoder(config.cnn_channels, len(config.image_features), config.cnn_extra_convs,
                                        config.cnn_groups)
            self.encoder_img_feat_input_proj = nn.Conv2d(config.cnn_channels[-1], config.dim_model, kernel_size=1)

    def forward(self, batch: dict[str, Tensor]):
        if OBS_IMAGES in batch:
            images = batch[OBS_IMAGES]
            if self.training and self.config.shift_pixels:
                images = [random_shift(img, self.config.shift_pixels) for img in images]
            batch = {**batch, OBS_IMAGES: [torch.cat(images, dim=-1)]}
        return super().forward(batch)


class ACTCNNPolicy(ACTPolicy):
    """ACT on cameras + state with a small image encoder trained from scratch."""

    config_class = ACTCNNConfig
    name = "act_cnn"

    def __init__(self, config: ACTCNNConfig, **kwargs):
        super().__init__(config, **kwargs)
        self.model = ACTCNN(config)
