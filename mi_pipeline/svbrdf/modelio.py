"""Building UNet predictors and saving / loading their weights (safetensors with metadata).

Metadata keys: ``arch`` (unet-rgb | unet-rgb-nogeom | unet-hf), ``preset`` (see unet.PRESETS),
``in_channels``, for unet-hf ``feature_channels`` (JSON list) and ``hf_width``, and once
`mi-pipeline calibrate` has fitted them, ``calibration`` (the roughness / metallic curves, JSON,
svbrdf/calibration.py) and ``calibration_fit`` (the dataset split they were fitted on),
``part_metal`` / ``part_metal_fit`` (the part metal head, JSON, svbrdf/partmetal.py, and its split)
and ``part_roughness`` / ``part_roughness_fit`` (the part roughness head, svbrdf/partroughness.py).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from torch import nn

from mi_pipeline.svbrdf.hyperfeatures import UNetHF
from mi_pipeline.svbrdf.inputs import in_channels
from mi_pipeline.svbrdf.unet import PRESETS, UNet

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"


def build_model(
    arch: str, preset: str = "lite", feature_channels: Sequence[int] | None = None, hf_width: int = 64
) -> nn.Module:
    """A freshly initialized model of ``arch`` with width ``preset`` (unet-hf needs ``feature_channels``)."""
    n = in_channels(arch)
    if arch == "unet-hf":
        if not feature_channels:
            raise ValueError("unet-hf needs the channel count of every hyperfeature map (feature_channels)")
        return UNetHF(feature_channels, preset, in_channels=n, hf_width=hf_width)
    return UNet(n, preset)


def model_metadata(model: nn.Module, arch: str) -> dict[str, str]:
    """Metadata describing ``model`` (string values, as safetensors stores them)."""
    meta = {"arch": arch, "preset": model.preset, "in_channels": str(model.in_channels)}
    if isinstance(model, UNetHF):
        meta["feature_channels"] = json.dumps(list(model.aggregate.feature_channels))
        meta["hf_width"] = str(model.aggregate.proj[0].out_channels)
    return meta


def save_model(model: nn.Module, path: str | Path, arch: str, half: bool = False,
               metadata: dict[str, str] | None = None) -> None:
    """Write ``model``'s weights with their metadata to ``path`` (.safetensors).

    ``half`` stores floating-point tensors as float16 (half the size, for shipping);
    :func:`load_model` casts them back to the model's float32. ``metadata``: further entries
    (the calibration keys of the module docstring).
    """
    from safetensors.torch import save_file

    model = getattr(model, "module", model)  # unwrap DistributedDataParallel
    state = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    if half:
        state = {k: v.half() if v.is_floating_point() else v for k, v in state.items()}
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    save_file(state, str(path), metadata={**(metadata or {}), **model_metadata(model, arch)})


def load_model(path: str | Path, arch: str) -> tuple[nn.Module, dict[str, str]]:
    """Load weights saved by :func:`save_model`, checking they are for ``arch``.

    Raises FileNotFoundError when ``path`` is missing and ValueError (one line) when the file's
    arch, preset, channel count or tensor shapes do not match.
    """
    from safetensors import safe_open
    from safetensors.torch import load_file

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(
            f"no {arch} weights at {path}: train them with `mi-pipeline train --arch {arch}` or pass --weights FILE"
        )
    where = f"weights {path}"
    try:
        with safe_open(str(path), framework="pt") as f:
            meta = dict(f.metadata() or {})
    except Exception as e:  # safetensors raises its own error types for a file that is not safetensors
        raise ValueError(f"{where} are not a readable safetensors file ({str(e).splitlines()[0]})") from None
    if meta.get("arch") != arch:
        raise ValueError(f"{where} are for arch {meta.get('arch')!r}, not {arch!r}")
    preset = meta.get("preset")
    if preset not in PRESETS:
        raise ValueError(f"{where} have unknown preset {preset!r}; known presets: {', '.join(PRESETS)}")
    if meta.get("in_channels") != str(in_channels(arch)):
        raise ValueError(
            f"{where} take {meta.get('in_channels')} input channels, but {arch} takes {in_channels(arch)}"
        )
    features = json.loads(meta["feature_channels"]) if "feature_channels" in meta else None
    model = build_model(arch, preset, features, int(meta.get("hf_width", 64)))
    try:
        model.load_state_dict(load_file(str(path)), strict=True)
    except RuntimeError as e:
        first = str(e).strip().splitlines()
        detail = first[1].strip() if len(first) > 1 else first[0]
        raise ValueError(f"{where} do not match the {arch} {preset!r} preset: {detail}") from None
    return model.eval(), meta
