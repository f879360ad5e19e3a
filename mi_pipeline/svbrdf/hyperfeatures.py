"""UNet-HF: the UNet-RGB topology on grayscale + geometry, mixed at its bottleneck with
diffusion hyperfeatures (Luo et al. 2023's aggregation network, the paper's appendix).

Hyperfeatures arrive as a list of torch tensors, one per (timestep, layer) pair of Stable
Diffusion's UNet decoder activations, each (B, C_i, H_i, W_i), in a fixed order (the
generation stage's hook defines it; the weights store the channel list).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn
from torch.nn import functional as F

from mi_pipeline.svbrdf.unet import UNet

# Channels of SD 1.5's decoder up-block resnet outputs (3 per block, 4 blocks), one timestep.
SD15_DECODER_CHANNELS: tuple[int, ...] = (1280,) * 6 + (640,) * 3 + (320,) * 3


class HyperfeatureAggregator(nn.Module):
    """(layer, timestep) feature maps -> one (B, width, h, w) hyperfeature tensor.

    Each map gets its own 1x1 projection to ``width`` and a bilinear resize to (h, w); the maps
    are then summed with learned softmax mixing weights over all (layer, timestep) entries.
    """

    def __init__(self, feature_channels: Sequence[int], width: int = 64) -> None:
        super().__init__()
        self.feature_channels = tuple(int(c) for c in feature_channels)
        self.proj = nn.ModuleList(nn.Conv2d(c, width, 1) for c in self.feature_channels)
        self.mix = nn.Parameter(torch.zeros(len(self.feature_channels)))

    def forward(self, features: Sequence[torch.Tensor], size: tuple[int, int]) -> torch.Tensor:
        """features: list of (B, C_i, H_i, W_i) matching ``feature_channels``; size: (h, w) -> (B, width, h, w)."""
        if len(features) != len(self.proj):
            raise ValueError(f"expected {len(self.proj)} hyperfeature maps, got {len(features)}")
        weights = torch.softmax(self.mix, dim=0)
        out = 0.0
        for w, proj, f in zip(weights, self.proj, features):
            f = F.interpolate(proj(f), size=size, mode="bilinear", align_corners=False)
            out = out + w * f
        return out


class UNetHF(nn.Module):
    """(B, 5, H, W) grayscale + depth + normals and hyperfeatures -> (B, 5, H, W) raw outputs.

    At the bottleneck (width C), the UNet's own features and the hyperfeatures are each encoded
    by a 3x3 conv + tanh to C/2 channels and concatenated back to C channels.
    """

    def __init__(
        self,
        feature_channels: Sequence[int],
        preset: str = "lite",
        in_channels: int = 5,
        hf_width: int = 64,
    ) -> None:
        super().__init__()
        self.unet = UNet(in_channels, preset)
        self.in_channels = in_channels
        self.preset = preset
        self.multiple = self.unet.multiple
        c = self.unet.bottleneck_channels
        self.aggregate = HyperfeatureAggregator(feature_channels, hf_width)
        self.encode_hf = nn.Conv2d(hf_width, c // 2, 3, padding=1)
        self.encode_mid = nn.Conv2d(c, c - c // 2, 3, padding=1)

    def forward(self, x: torch.Tensor, features: Sequence[torch.Tensor]) -> torch.Tensor:
        """x: (B, 5, H, W); features: list of (B, C_i, H_i, W_i) -> (B, 5, H, W)."""

        def mix(mid: torch.Tensor) -> torch.Tensor:
            hf = self.aggregate([f.to(mid.dtype) for f in features], tuple(mid.shape[-2:]))
            return torch.cat([torch.tanh(self.encode_mid(mid)), torch.tanh(self.encode_hf(hf))], dim=1)

        return self.unet(x, bottleneck_hook=mix)
