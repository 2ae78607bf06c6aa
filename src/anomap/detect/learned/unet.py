"""The crack segmenter's network: a small U-Net (Ronneberger et al. 2015) in PyTorch.

Five levels of two 3x3 convolutions with batch norm and ReLU, max-pool down, bilinear up and
concatenated skips, one logit per pixel. Widths 8-16-32-64-128 (0.49 M parameters, 2 MB as ONNX):
the deepest level sees 16x coarser than the image, enough context to tell a crack from a joint
or a stain on 480 x 320 images, and one 480 x 320 image runs in about 35 ms on one core with
ONNX Runtime. Fully convolutional: any image whose sides are multiples of 16 (the segmenter
pads to that).
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional


def stride_of(widths: tuple[int, ...]) -> int:
    """The multiple the input's sides must have: 2 ** (levels - 1)."""
    return int(2 ** (len(widths) - 1))


def _block(c_in: int, c_out: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, 3, padding=1, bias=False),
        nn.BatchNorm2d(c_out),
        nn.ReLU(inplace=True),
        nn.Conv2d(c_out, c_out, 3, padding=1, bias=False),
        nn.BatchNorm2d(c_out),
        nn.ReLU(inplace=True),
    )


class UNet(nn.Module):
    """(N, 3, H, W) normalised image -> (N, 1, H, W) crack logits; H, W multiples of
    :func:`stride_of` (``widths``)."""

    def __init__(self, widths: tuple[int, ...] = (8, 16, 32, 64, 128), in_channels: int = 3):
        super().__init__()
        self.widths = tuple(widths)
        self.encoders = nn.ModuleList()
        c = in_channels
        for w in widths:
            self.encoders.append(_block(c, w))
            c = w
        self.decoders = nn.ModuleList()
        for w in reversed(widths[:-1]):
            self.decoders.append(_block(c + w, w))
            c = w
        self.head = nn.Conv2d(c, 1, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        skips: list[torch.Tensor] = []
        for i, enc in enumerate(self.encoders):
            if i:
                x = functional.max_pool2d(x, 2)
            x = enc(x)
            skips.append(x)
        for dec, skip in zip(self.decoders, reversed(skips[:-1]), strict=True):
            x = functional.interpolate(x, scale_factor=2.0, mode="bilinear", align_corners=False)
            x = dec(torch.cat([x, skip], dim=1))
        out: torch.Tensor = self.head(x)
        return out


__all__ = ["UNet", "stride_of"]
