"""marigold-iid: Marigold intrinsic image decomposition (appearance model) through diffusers, local weights only.

diffusers' ``MarigoldIntrinsicsPipeline`` denoises the latents of several target images
conditioned on the view's latent. The appearance model (``prs-eth/marigold-iid-appearance``)
declares its targets in ``target_properties`` of its ``model_index.json``: albedo, and a
"material" image stacking roughness and metallicity in its channels. This module reads that
declaration, not a hard-coded layout, the way diffusers' own ``visualize_intrinsics`` does.

Mapping onto our conventions (io/images.py, DESIGN.md "Conventions"):

- basecolor (H, W, 3) linear = albedo decoded from sRGB when its ``prediction_space`` is
  "srgb" (values stored sRGB-encoded, as diffusers' visualisation treats them), as is when
  "linear";
- roughness (H, W) = the roughness channel, kept as it is: perceptual roughness r
  (alpha = r^2) like glTF and Mitsuba's principled BSDF, the convention of the principled
  BRDF maps of InteriorVerse on which the appearance model was trained (Marigold-IID,
  Ke et al. 2025);
- metallic (H, W) = the metallicity channel, as it is.

Outputs are in [0, 1] already (the pipeline clips its decoded targets).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch

from mi_pipeline.io.images import srgb_to_linear
from mi_pipeline.optional import require
from mi_pipeline.registry import PREDICTORS
from mi_pipeline.svbrdf.predictors import Maps, ViewInput

if TYPE_CHECKING:
    from mi_pipeline.configs import MarigoldConfig, PredictConfig

MODELS_ENV = "MI_PIPELINE_MODELS"
FOLDER = "marigold-iid-appearance"
# Our map -> the target name the appearance model gives it.
TARGETS = {"basecolor": "albedo", "roughness": "roughness", "metallic": "metallicity"}


def model_folder(weights: str | Path | None) -> Path:
    """``weights``, else $MI_PIPELINE_MODELS/marigold-iid-appearance; FileNotFoundError (one line) when it is not a model folder."""
    if weights is not None:
        folder = Path(weights)
    elif os.environ.get(MODELS_ENV):
        folder = Path(os.environ[MODELS_ENV]) / FOLDER
    else:
        folder = None
    if folder is None or not (folder / "model_index.json").is_file():
        where = "no --weights and no $MI_PIPELINE_MODELS" if folder is None else f"no model_index.json in {folder}"
        raise FileNotFoundError(f"marigold-iid weights not found ({where}): put a diffusers copy of "
                                f"prs-eth/marigold-iid-appearance-v1-1 in $MI_PIPELINE_MODELS/{FOLDER}/ or pass --weights DIR")
    return folder


def target_channels(props: dict) -> dict[str, tuple[int, int | None, str]]:
    """Where each of our maps lies in the pipeline's output: {map: (target index, channel or None for RGB, space)}.

    ``props`` is the pipeline's ``target_properties``; ValueError when it lacks one of the three targets.
    """
    found: dict[str, tuple[int, int | None, str]] = {}
    for i, name in enumerate(props.get("target_names", [])):
        p = props.get(name, {})
        if p.get("prediction_space") == "stack":
            for c, sub in enumerate(p.get("sub_target_names", [])):
                if sub is not None:
                    found[sub] = (i, c, props.get(sub, {}).get("prediction_space", "srgb"))
        else:
            found[name] = (i, None, p.get("prediction_space", "srgb"))
    missing = [t for t in TARGETS.values() if t not in found]
    if missing:
        raise ValueError(f"marigold-iid needs the appearance model (targets albedo, roughness, metallicity); "
                         f"this one predicts {', '.join(props.get('target_names', [])) or 'nothing'}")
    return {ours: found[theirs] for ours, theirs in TARGETS.items()}


@PREDICTORS.register("marigold-iid", inputs=("rgb",), extra="diffusion",
                     summary="Marigold intrinsic decomposition, appearance model (local diffusers weights)")
class MarigoldIIDPredictor:
    """marigold-iid: albedo / roughness / metallicity from diffusers' MarigoldIntrinsicsPipeline."""

    def __init__(self, weights: str | Path | None = None, device: str = "cpu", options: MarigoldConfig | None = None,
                 name: str = "marigold-iid") -> None:
        from mi_pipeline.configs import MarigoldConfig

        diffusers = require("diffusers", "diffusion", "the marigold-iid predictor", also=("transformers",))
        self.name, self.device = name, torch.device(device)
        self.options = options or MarigoldConfig()
        folder = model_folder(weights)
        try:
            pipe = diffusers.MarigoldIntrinsicsPipeline.from_pretrained(str(folder), local_files_only=True)
            self.pipe = pipe.to(self.device)
        except (OSError, ValueError, KeyError) as e:
            raise ValueError(f"{folder}: not a loadable MarigoldIntrinsicsPipeline ({str(e).splitlines()[0]})") from None
        self.pipe.set_progress_bar_config(disable=True)
        self.channels = target_channels(self.pipe.target_properties or {})
        self.steps = self.options.steps or self.pipe.default_denoising_steps
        if self.steps is None:
            raise ValueError(f"{folder}: the model names no default_denoising_steps; pass --marigold.steps N")
        res = self.options.processing_res
        self.res = res if res is not None else (self.pipe.default_processing_resolution or 0)

    @staticmethod
    def default_weights() -> Path:
        """The model folder under $MI_PIPELINE_MODELS (hashed into the predict stage's key, so new weights re-run it)."""
        return model_folder(None)

    @classmethod
    def from_config(cls, cfg: PredictConfig) -> MarigoldIIDPredictor:
        return cls(cfg.weights, cfg.device, cfg.marigold, cfg.predictor)

    @torch.inference_mode()
    def predict(self, view: ViewInput) -> Maps:
        image = torch.from_numpy(np.ascontiguousarray(np.asarray(view.rgb, np.float32).transpose(2, 0, 1)))[None]
        generator = torch.Generator(device=self.device).manual_seed(self.options.seed)
        # (T, H, W, 3) in [0, 1] at the view's size: one image, T targets in target_names order.
        out = self.pipe(image.to(self.device), num_inference_steps=self.steps, ensemble_size=self.options.ensemble_size,
                        processing_resolution=self.res, generator=generator, output_type="np").prediction
        maps = {}
        for ours, (target, channel, space) in self.channels.items():
            a = np.asarray(out[target], np.float32)
            a = a if channel is None else a[..., channel]
            a = srgb_to_linear(a) if space == "srgb" else np.clip(a, 0.0, 1.0)
            maps[ours] = a.mean(axis=-1) if ours != "basecolor" and a.ndim == 3 else a
        return {k: np.ascontiguousarray(v, dtype=np.float32) for k, v in maps.items()}
