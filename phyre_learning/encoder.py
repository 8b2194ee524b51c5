"""The frame encoder shared by the pixel models (seed paper §3.1 and §4: "a ResNet-18 truncated" to a
spatial feature map, one frame at a time, 7 one-hot colour channels in).

The paper's encoder is ResNet-18's full convolutional trunk (7×7 stride-2 stem, max-pool, four stages
of two basic blocks, 512×8×8 out of 256×256). ``widths`` and ``blocks`` scale it down: the CPU
preset keeps a 3×3 stem without max-pool and three one-block stages, 64×8×8 out of 64×64.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from phyre_bench.constants import NUM_COLORS


@dataclass(frozen=True)
class EncoderConfig:
    widths: tuple = (32, 64, 64)  # channels per stage; every stage after the first halves H, W
    blocks: int = 1  # basic blocks per stage (ResNet-18: 2)
    resnet_stem: bool = False  # 7×7 stride-2 conv + max-pool (ResNet) instead of a 3×3 stride-2 conv

    @property
    def stride(self) -> int:
        return (4 if self.resnet_stem else 2) * 2 ** (len(self.widths) - 1)

    @property
    def channels(self) -> int:
        return self.widths[-1]


class BasicBlock(nn.Module):
    """ResNet's basic block: two 3×3 convs with batch norm and a (projected) shortcut."""

    def __init__(self, c_in: int, c_out: int, stride: int):
        super().__init__()
        self.conv1 = nn.Conv2d(c_in, c_out, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(c_out)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(c_out)
        self.shortcut = nn.Identity() if stride == 1 and c_in == c_out else nn.Sequential(
            nn.Conv2d(c_in, c_out, 1, stride, bias=False), nn.BatchNorm2d(c_out))

    def forward(self, x):
        if torch.is_grad_enabled():
            y = torch.relu(self.bn1(self.conv1(x)))
            return torch.relu(self.bn2(self.conv2(y)) + self.shortcut(x))
        # serving: the same operations, each writing into the tensor the one before made
        y = self.bn1(self.conv1(x)).relu_()
        return self.bn2(self.conv2(y)).add_(self.shortcut(x)).relu_()


class FrameEncoder(nn.Module):
    """B×7×H×W one-hot frames → B×C×H/s×W/s features (s = ``config.stride``)."""

    def __init__(self, config: EncoderConfig = EncoderConfig(), in_channels: int = NUM_COLORS):
        super().__init__()
        first = config.widths[0]
        if config.resnet_stem:
            stem = [nn.Conv2d(in_channels, first, 7, 2, 3, bias=False), nn.BatchNorm2d(first),
                    nn.ReLU(), nn.MaxPool2d(3, 2, 1)]
        else:
            stem = [nn.Conv2d(in_channels, first, 3, 2, 1, bias=False), nn.BatchNorm2d(first),
                    nn.ReLU()]
        layers, c_in = [], first
        for i, width in enumerate(config.widths):
            for b in range(config.blocks):
                layers.append(BasicBlock(c_in, width, 2 if i > 0 and b == 0 else 1))
                c_in = width
        self.net = nn.Sequential(*stem, *layers)

    def forward(self, x):
        return self.net(x)

    def encode_video(self, x):
        """B×T×7×H×W → B×T×C×h×w: time folded into the batch, each frame encoded alone."""
        b, t = x.shape[:2]
        y = self.net(x.flatten(0, 1))
        return y.unflatten(0, (b, t))
