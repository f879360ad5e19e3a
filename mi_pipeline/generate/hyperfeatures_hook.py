"""Capture Stable Diffusion's UNet decoder activations (diffusion hyperfeatures) during generation.

Forward hooks on every resnet of the UNet's ``up_blocks`` record its output while recording is
on. A view's hyperfeatures are a list of (1, C, h, w) tensors ordered (timestep, layer):
timesteps in denoising order (high noise first), layers in decoder order (coarse first). For
SD 1.5 one timestep gives 12 maps with the channels of
:data:`mi_pipeline.svbrdf.hyperfeatures.SD15_DECODER_CHANNELS`; the list feeds
:class:`~mi_pipeline.svbrdf.hyperfeatures.UNetHF` as is.

Files: RUN/views/NN/hyperfeatures.safetensors holds tensors ``000``, ``001``, ... in list order,
with metadata ``timesteps`` and ``layers`` (comma-separated integers / one integer).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import torch
from torch import nn


def decoder_channels(unet: nn.Module) -> tuple[int, ...]:
    """Output channels of each up-block resnet of a UNet2DConditionModel, in decoder order (one timestep)."""
    return tuple(int(r.out_channels) for block in unet.up_blocks for r in block.resnets)


class DecoderFeatureHook:
    """Records the up-block resnet outputs of ``unet`` inside :meth:`recording`.

    Only the last batch element is kept (the text-conditioned half under classifier-free
    guidance), moved to the CPU as ``dtype``.

    Args:
        unet: a diffusers UNet2DConditionModel.
        dtype: storage dtype of the captured maps (float16 halves the memory: SD 1.5 at 512²
            gives ~14 MB per timestep).
    """

    def __init__(self, unet: nn.Module, dtype: torch.dtype = torch.float16) -> None:
        self.channels = decoder_channels(unet)
        self.dtype = dtype
        self._active = False
        self._captured: list[torch.Tensor] = []
        self._handles = [r.register_forward_hook(self._hook) for block in unet.up_blocks for r in block.resnets]

    def _hook(self, module: nn.Module, inputs: tuple, output: torch.Tensor) -> None:
        if self._active:
            self._captured.append(output[-1:].detach().to("cpu", self.dtype))

    @contextmanager
    def recording(self, enabled: bool = True) -> Iterator[None]:
        """Record the decoder maps of the UNet calls made inside (when ``enabled``)."""
        self._active = enabled
        try:
            yield
        finally:
            self._active = False

    def take(self) -> list[torch.Tensor]:
        """The maps recorded since the last call, in call order; clears them."""
        out, self._captured = self._captured, []
        return out

    def remove(self) -> None:
        """Unregister the hooks."""
        for h in self._handles:
            h.remove()
        self._handles = []


def save_hyperfeatures(path: str | Path, features: Sequence[torch.Tensor], timesteps: Sequence[int], layers: int) -> None:
    """Write one view's hyperfeatures (list of (1, C, h, w), ordered (timestep, layer)) to a safetensors file."""
    from safetensors.torch import save_file

    if len(features) != len(timesteps) * layers:
        raise ValueError(f"{len(features)} maps do not make {len(timesteps)} timesteps x {layers} layers")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = {"timesteps": ",".join(str(int(t)) for t in timesteps), "layers": str(int(layers))}
    save_file({f"{i:03d}": f.contiguous() for i, f in enumerate(features)}, str(path), metadata=meta)


def load_hyperfeatures(path: str | Path) -> tuple[list[torch.Tensor], list[int], int]:
    """Read a file of :func:`save_hyperfeatures`: (maps in (timestep, layer) order, timesteps, layers)."""
    from safetensors import safe_open

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no hyperfeatures file (generate the views with hyperfeatures on)")
    with safe_open(str(path), framework="pt") as f:
        meta = f.metadata() or {}
        features = [f.get_tensor(k) for k in sorted(f.keys())]
    timesteps = [int(t) for t in meta.get("timesteps", "").split(",") if t]
    return features, timesteps, int(meta.get("layers", len(features)))
