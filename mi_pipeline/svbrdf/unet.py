"""The paper's UNet-RGB in plain torch (no diffusers needed).

Same topology as diffusers' ``UNet2DModel`` with every block a ``DownBlock2D`` /
``UpBlock2D`` (residual blocks, no attention), ``norm_num_groups=1`` and no time
embedding: conv_in, one down block per width (``layers`` residual blocks, then a stride-2
conv except in the last), a middle block of two residual blocks, one up block per width
in reverse (``layers + 1`` residual blocks eating the skip connections, then nearest x2
upsampling + conv except in the last), GroupNorm + SiLU + conv_out.

A preset with ``stem > 1`` (only ``lite``) runs that UNet at 1/stem resolution: the input is
folded by pixel-unshuffle (space to depth), the output unfolded by pixel-shuffle to 8
channels at full resolution, concatenated with the input and refined by two 3x3 convs.
On the CPU convolution cost is what counts, and the full-resolution level dominates it.

Inputs are (B, C, H, W) with H and W multiples of ``stem * 2 ** (len(widths) - 1)``; outputs
are (B, 5, H, W) raw values, mapped to [0, 1] by :func:`decode_output`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch
from torch import nn
from torch.nn import functional as F

OUT_CHANNELS = 5
_TAIL = 8  # channels of the unfolded full-resolution features of a stem > 1 preset


@dataclass(frozen=True)
class Preset:
    """A UNet preset: ``widths`` per level, ``layers`` residual blocks per down block, ``stem`` fold factor."""

    widths: tuple[int, ...]
    layers: int
    stem: int = 1


PRESETS: dict[str, Preset] = {
    # diffusers' UNet2DModel defaults (block_out_channels 224..896, 2 layers), as the paper keeps them.
    "paper": Preset((224, 448, 672, 896), 2),
    # The DDPM-style widths (128, 128, 256, 256, 512, 512) with 2 layers (~92M parameters).
    "ddpm": Preset((128, 128, 256, 256, 512, 512), 2),
    # A CPU-friendly variant (~3.9M parameters): folded by 4, a 512^2 pass in ~0.23 s on 2 cores.
    "lite": Preset((32, 64, 128, 128), 1, stem=4),
}


def get_preset(name: str) -> Preset:
    """Return the preset called ``name``; unknown names raise ValueError listing the known ones."""
    if name not in PRESETS:
        raise ValueError(f"unknown UNet preset {name!r}; known presets: {', '.join(PRESETS)}")
    return PRESETS[name]


class ResBlock(nn.Module):
    """Residual block as diffusers' ResnetBlock2D without time embedding: (B, cin, H, W) -> (B, cout, H, W)."""

    def __init__(self, cin: int, cout: int) -> None:
        super().__init__()
        self.norm1 = nn.GroupNorm(1, cin)
        self.conv1 = nn.Conv2d(cin, cout, 3, padding=1)
        self.norm2 = nn.GroupNorm(1, cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, padding=1)
        self.shortcut = nn.Conv2d(cin, cout, 1) if cin != cout else nn.Identity()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = self.conv1(F.silu(self.norm1(x)))
        h = self.conv2(F.silu(self.norm2(h)))
        return self.shortcut(x) + h


class Upsample(nn.Module):
    """Nearest x2 upsampling followed by a 3x3 conv."""

    def __init__(self, c: int) -> None:
        super().__init__()
        self.conv = nn.Conv2d(c, c, 3, padding=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.conv(F.interpolate(x, scale_factor=2.0, mode="nearest"))


class UNet(nn.Module):
    """UNet-RGB: (B, in_channels, H, W) -> (B, 5, H, W) raw outputs.

    ``bottleneck_hook``, when given to :meth:`forward`, maps the middle-block output
    (B, widths[-1], H / 2**(L-1), W / 2**(L-1)) to a tensor of the same shape (UNet-HF uses it).
    """

    def __init__(self, in_channels: int, preset: str = "lite") -> None:
        super().__init__()
        p = get_preset(preset)
        self.in_channels = in_channels
        self.preset = preset
        widths, layers, self.stem = p.widths, p.layers, p.stem
        self.multiple = self.stem * 2 ** (len(widths) - 1)
        self.conv_in = nn.Conv2d(in_channels * self.stem**2, widths[0], 3, padding=1)

        # Down path: remember every output channel count that becomes a skip connection.
        self.down = nn.ModuleList()
        self.downsample = nn.ModuleList()
        skips = [widths[0]]
        c = widths[0]
        for i, w in enumerate(widths):
            blocks = nn.ModuleList()
            for _ in range(layers):
                blocks.append(ResBlock(c, w))
                c = w
                skips.append(c)
            self.down.append(blocks)
            last = i == len(widths) - 1
            self.downsample.append(nn.Identity() if last else nn.Conv2d(c, c, 3, stride=2, padding=1))
            if not last:
                skips.append(c)

        self.mid = nn.Sequential(ResBlock(c, c), ResBlock(c, c))

        # Up path: each block consumes layers + 1 skips, widest level first.
        self.up = nn.ModuleList()
        self.upsample = nn.ModuleList()
        for i, w in enumerate(reversed(widths)):
            blocks = nn.ModuleList()
            for _ in range(layers + 1):
                blocks.append(ResBlock(c + skips.pop(), w))
                c = w
            self.up.append(blocks)
            last = i == len(widths) - 1
            self.upsample.append(nn.Identity() if last else Upsample(c))

        self.norm_out = nn.GroupNorm(1, c)
        self.bottleneck_channels = widths[-1]
        if self.stem == 1:
            self.conv_out = nn.Conv2d(c, OUT_CHANNELS, 3, padding=1)
        else:
            self.conv_out = nn.Conv2d(c, _TAIL * self.stem**2, 3, padding=1)
            self.refine = nn.Sequential(
                nn.Conv2d(_TAIL + in_channels, 2 * _TAIL, 3, padding=1),
                nn.SiLU(),
                nn.Conv2d(2 * _TAIL, OUT_CHANNELS, 3, padding=1),
            )

    def forward(
        self, x: torch.Tensor, bottleneck_hook: Callable[[torch.Tensor], torch.Tensor] | None = None
    ) -> torch.Tensor:
        """(B, in_channels, H, W) -> (B, 5, H, W); H, W multiples of ``self.multiple``."""
        if x.shape[-2] % self.multiple or x.shape[-1] % self.multiple:
            raise ValueError(f"UNet input size {tuple(x.shape[-2:])} is not a multiple of {self.multiple}")
        h = self.conv_in(F.pixel_unshuffle(x, self.stem) if self.stem > 1 else x)
        skips = [h]
        for blocks, down in zip(self.down, self.downsample):
            for block in blocks:
                h = block(h)
                skips.append(h)
            if not isinstance(down, nn.Identity):
                h = down(h)
                skips.append(h)
        h = self.mid(h)
        if bottleneck_hook is not None:
            h = bottleneck_hook(h)
        for blocks, up in zip(self.up, self.upsample):
            for block in blocks:
                h = block(torch.cat([h, skips.pop()], dim=1))
            h = up(h)
        h = self.conv_out(F.silu(self.norm_out(h)))
        if self.stem == 1:
            return h
        # Unfold to full resolution and refine with the input, so fine detail survives the fold.
        return self.refine(torch.cat([F.pixel_shuffle(h, self.stem), x], dim=1))


def decode_output(raw: torch.Tensor, straight_through: bool = False) -> torch.Tensor:
    """Map raw (B, 5, H, W) outputs to [0, 1] by 0.5 * clamp(x, -1, 1) + 0.5 (the paper's mapping).

    With ``straight_through`` (training) the clamp passes gradients as if it were the
    identity: a plain clamp has zero gradient outside [-1, 1], so a channel pushed there
    (metallic, which is mostly 0) would never come back.
    """
    y = raw.clamp(-1.0, 1.0)
    if straight_through:
        y = raw + (y - raw).detach()
    return 0.5 * y + 0.5


def count_parameters(model: nn.Module) -> int:
    """Number of trainable parameters."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
