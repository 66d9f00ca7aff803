"""The VGG-style labeling network: a 52x52 depth image in, 19 normalized marker positions out."""

from __future__ import annotations

import torch
from torch import nn

DOWNSAMPLING = ("pool", "stride")
"""How a block halves the image: a 2x2 max-pool after its convolutions, or a first
convolution of stride 2 (a quarter of the block's arithmetic and no pooling layer)."""


class LabelNet(nn.Module):
    """VGG-style regressor: blocks of 3x3 convolutions that halve the image (2x2 max-pooling
    or a stride of 2), then two FC layers.

    Input (B, 1, 52, 52) depth images; output (B, n_markers, 3) positions in the image's
    normalized frame (x, y, depth value; see bridge.labeling.image).
    """

    def __init__(
        self,
        channels: tuple[int, ...] = (16, 32, 64),
        convs_per_block: int = 2,
        hidden: int = 256,
        n_markers: int = 19,
        size: int = 52,
        downsample: str = "pool",
    ) -> None:
        super().__init__()
        if downsample not in DOWNSAMPLING:
            raise ValueError(f"downsample must be one of {DOWNSAMPLING}, got {downsample!r}")
        if convs_per_block < 1:
            raise ValueError(f"convs_per_block must be >= 1, got {convs_per_block!r}")
        layers: list[nn.Module] = []
        c_in = 1
        for c in channels:
            for k in range(convs_per_block):
                stride = 2 if downsample == "stride" and k == 0 else 1
                layers += [nn.Conv2d(c_in, c, 3, stride=stride, padding=1), nn.BatchNorm2d(c),
                           nn.ReLU(inplace=True)]
                c_in = c
            if downsample == "pool":
                layers.append(nn.MaxPool2d(2))
                size //= 2
            else:
                size = (size + 1) // 2
        self.features = nn.Sequential(*layers)
        self.head = nn.Sequential(
            nn.Flatten(),
            nn.Linear(c_in * size * size, hidden),
            nn.ReLU(inplace=True),
            nn.Linear(hidden, n_markers * 3),
        )
        self.n_markers = n_markers

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, 1, 52, 52) -> (B, n_markers, 3)."""
        return self.head(self.features(x)).view(-1, self.n_markers, 3)
