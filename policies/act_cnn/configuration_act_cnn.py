"""Config of `act_cnn`: lerobot's ACTConfig with its camera encoder described by `cnn_channels` instead of a
torchvision ResNet (no pretrained weights exist for it, so nothing is ever downloaded), and a random-shift
augmentation of the images while training."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs.policies import PreTrainedConfig
from lerobot.policies.act.configuration_act import ACTConfig


@PreTrainedConfig.register_subclass("act_cnn")
@dataclass
class ACTCNNConfig(ACTConfig):
    """ACT whose camera encoder is `ConvEncoder`: per entry of `cnn_channels` a stride-2 convolution (5×5 for the
    first, 3×3 after) and `cnn_extra_convs` stride-1 3×3 convolutions per stage from the second on, each followed
    by GroupNorm (`cnn_groups` groups) and ReLU. Every camera goes through the same encoder, and their feature maps
    (stride 2^len(cnn_channels), e.g. 5×6 for 72×96 images and four stages) lie side by side, so ACT's 2-D
    positional embedding tells the cameras apart (lerobot's ACT gives every camera the same positions).

    shift_pixels: while training, each image of each sample moves by up to ± this many pixels in x and y (edge
    pixels repeated; DrQ's random shift), the regulariser of image policies learnt from few demonstrations.
    `vision_backbone` is ACT's and unused; `pretrained_backbone_weights` must stay None."""

    pretrained_backbone_weights: str | None = None
    cnn_channels: tuple[int, ...] = (32, 64, 128, 128)
    cnn_extra_convs: int = 0
    cnn_groups: int = 8
    shift_pixels: int = 4

    def __post_init__(self):
        super().__post_init__()
        if self.pretrained_backbone_weights is not None:
            raise ValueError("pretrained_backbone_weights: act_cnn's encoder trains from scratch; it must be None")
        if not self.cnn_channels or any(int(c) <= 0 or int(c) % self.cnn_groups for c in self.cnn_channels):
            raise ValueError(f"cnn_channels: positive multiples of cnn_groups={self.cnn_groups}, got "
                             f"{self.cnn_channels}")
        if self.cnn_extra_convs < 0:
            raise ValueError(f"cnn_extra_convs: must be >= 0, got {self.cnn_extra_convs}")
        if self.shift_pixels < 0:
            raise ValueError(f"shift_pixels: must be >= 0, got {self.shift_pixels}")
        self.cnn_channels = tuple(int(c) for c in self.cnn_channels)

    def validate_features(self) -> None:
        super().validate_features()
        shapes = {tuple(ft.shape) for ft in self.image_features.values()}
        if len(shapes) > 1:
            raise ValueError(f"input_features: act_cnn's cameras must share one image shape, got {sorted(shapes)}")
