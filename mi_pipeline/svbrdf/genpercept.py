"""GenPercept: a single-step diffusion SVBRDF predictor (Xu et al. 2024, the paper's appendix).

The image's VAE latent goes once through Stable Diffusion's UNet at a fixed timestep with the
empty-prompt text embedding; the VAE decoder turns the result into features (its last conv
replaced by our head) and a head outputs 5 channels, mapped to [0, 1] like the UNets.
With geometry, a per-pixel MLP (5 -> 16 -> 32, ReLU) encodes depth, normals and mask, the
decoder head gives 32 features, and a two-layer MLP (64 -> 32 -> 5) fuses both.

Weights folder layout (diffusers ``save_pretrained`` folders, loaded with local_files_only):
  DIR/unet/                          UNet2DConditionModel
  DIR/vae/                           AutoencoderKL
  DIR/head.safetensors               head weights; metadata arch=genpercept, geometry 0|1, timestep
  DIR/empty_text_embedding.safetensors   tensor "embedding" (1, L, D), or instead
  DIR/text_encoder/ + DIR/tokenizer/     a CLIP text encoder that encodes the empty prompt
Needs the ``diffusion`` extra (diffusers, transformers).
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

from mi_pipeline.optional import require

DEFAULT_TIMESTEP = 999
GEOMETRY_CHANNELS = 5  # normalized depth, normals (3), mask


class GenPerceptHead(nn.Module):
    """Decoder features (B, c, H, W) [+ geometry (B, 5, H, W)] -> (B, 5, H, W) raw outputs."""

    def __init__(self, in_channels: int, geometry: bool = False) -> None:
        super().__init__()
        self.geometry = geometry
        self.conv_out = nn.Conv2d(in_channels, 32 if geometry else 5, 3, padding=1)
        if geometry:
            self.geo = nn.Sequential(
                nn.Conv2d(GEOMETRY_CHANNELS, 16, 1), nn.ReLU(), nn.Conv2d(16, 32, 1), nn.ReLU()
            )
            self.fuse = nn.Sequential(nn.Conv2d(64, 32, 1), nn.ReLU(), nn.Conv2d(32, 5, 1))

    def forward(self, features: torch.Tensor, geometry: torch.Tensor | None = None) -> torch.Tensor:
        h = self.conv_out(features)
        if not self.geometry:
            return h
        if geometry is None:
            raise ValueError("this GenPercept head was trained with geometry: pass depth, normals and mask")
        return self.fuse(torch.cat([h, self.geo(geometry)], dim=1))


class GenPercept(nn.Module):
    """rgb (B, 3, H, W) in [-1, 1] [+ geometry (B, 5, H, W)] -> (B, 5, H, W) raw outputs."""

    def __init__(self, unet: nn.Module, vae: nn.Module, head: GenPerceptHead, text_embedding: torch.Tensor,
                 timestep: int = DEFAULT_TIMESTEP) -> None:
        super().__init__()
        self.unet, self.vae, self.head = unet, vae, head
        self.register_buffer("text_embedding", text_embedding)
        self.timestep = timestep
        # The decoder's own RGB conv is replaced by the head: the decoder returns features.
        self.vae.decoder.conv_out = nn.Identity()
        vae_factor = 2 ** (len(vae.config.block_out_channels) - 1)
        self.multiple = vae_factor * 2 ** (len(unet.config.block_out_channels) - 1)

    def forward(self, rgb: torch.Tensor, geometry: torch.Tensor | None = None) -> torch.Tensor:
        scale = self.vae.config.scaling_factor
        latent = self.vae.encode(rgb).latent_dist.mode() * scale
        t = torch.full((rgb.shape[0],), self.timestep, device=rgb.device, dtype=torch.long)
        text = self.text_embedding.expand(rgb.shape[0], -1, -1).to(latent.dtype)
        pred = self.unet(latent, t, encoder_hidden_states=text).sample
        features = self.vae.decode(pred / scale).sample
        return self.head(features, geometry)


def _empty_text_embedding(folder: Path) -> torch.Tensor:
    """(1, L, D) text embedding of the empty prompt, from a stored tensor or the CLIP text encoder."""
    from safetensors.torch import load_file

    stored = folder / "empty_text_embedding.safetensors"
    if stored.is_file():
        return load_file(str(stored))["embedding"].float()
    from transformers import CLIPTextModel, CLIPTokenizer

    tokenizer = CLIPTokenizer.from_pretrained(str(folder / "tokenizer"), local_files_only=True)
    encoder = CLIPTextModel.from_pretrained(str(folder / "text_encoder"), local_files_only=True)
    ids = tokenizer([""], padding="max_length", max_length=tokenizer.model_max_length,
                    truncation=True, return_tensors="pt").input_ids
    with torch.no_grad():
        return encoder(ids)[0].float()


def check_folder(folder: str | Path) -> Path:
    """Return ``folder`` as a Path, or raise FileNotFoundError naming the first missing part."""
    folder = Path(folder)
    hint = f"put a GenPercept weights folder at {folder} (or pass --weights DIR)"
    for part in ("unet", "vae"):
        if not (folder / part / "config.json").is_file():
            raise FileNotFoundError(f"GenPercept weights incomplete: missing {folder / part}/ (diffusers folder); {hint}")
    if not (folder / "head.safetensors").is_file():
        raise FileNotFoundError(f"GenPercept weights incomplete: missing {folder / 'head.safetensors'}; {hint}")
    has_text = (folder / "text_encoder").is_dir() and (folder / "tokenizer").is_dir()
    if not (folder / "empty_text_embedding.safetensors").is_file() and not has_text:
        raise FileNotFoundError(
            f"GenPercept weights incomplete: missing {folder / 'empty_text_embedding.safetensors'} "
            f"(or text_encoder/ + tokenizer/); {hint}"
        )
    return folder


def load_genpercept(folder: str | Path, device: str = "cpu") -> GenPercept:
    """Load a GenPercept model from a local weights folder (layout in the module docstring)."""
    from safetensors import safe_open
    from safetensors.torch import load_file

    folder = check_folder(folder)
    diffusers = require("diffusers", "diffusion", "the genpercept predictor")
    unet = diffusers.UNet2DConditionModel.from_pretrained(str(folder / "unet"), local_files_only=True)
    vae = diffusers.AutoencoderKL.from_pretrained(str(folder / "vae"), local_files_only=True)
    head_path = folder / "head.safetensors"
    with safe_open(str(head_path), framework="pt") as f:
        meta = dict(f.metadata() or {})
    if meta.get("arch") != "genpercept":
        raise ValueError(f"{head_path} is for arch {meta.get('arch')!r}, not 'genpercept'")
    head = GenPerceptHead(vae.decoder.conv_out.in_channels, geometry=meta.get("geometry") == "1")
    try:
        head.load_state_dict(load_file(str(head_path)), strict=True)
    except RuntimeError as e:
        raise ValueError(f"{head_path} does not match this VAE decoder: {str(e).splitlines()[-1].strip()}") from None
    model = GenPercept(unet, vae, head, _empty_text_embedding(folder), int(meta.get("timestep", DEFAULT_TIMESTEP)))
    return model.to(device).eval()


def save_genpercept(folder: str | Path, unet: nn.Module, vae: nn.Module, head: GenPerceptHead,
                    text_embedding: torch.Tensor, timestep: int = DEFAULT_TIMESTEP) -> None:
    """Write a weights folder :func:`load_genpercept` reads: unet/, vae/ (unmodified diffusers
    models), head.safetensors and empty_text_embedding.safetensors ((1, L, D))."""
    from safetensors.torch import save_file

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    unet.save_pretrained(str(folder / "unet"))
    vae.save_pretrained(str(folder / "vae"))
    meta = {"arch": "genpercept", "geometry": "1" if head.geometry else "0", "timestep": str(timestep)}
    save_file({k: v.contiguous() for k, v in head.state_dict().items()}, str(folder / "head.safetensors"), metadata=meta)
    save_file({"embedding": text_embedding.contiguous()}, str(folder / "empty_text_embedding.safetensors"))


def geometry_input(depth_norm: torch.Tensor, normals: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """(B, 1, H, W) normalized depth, (B, 3, H, W) normals, (B, 1, H, W) mask -> (B, 5, H, W)."""
    return torch.cat([depth_norm, normals, mask.to(depth_norm.dtype)], dim=1)

