"""The ``diffusers`` generator: Stable Diffusion 1.5 + ControlNet v1.1, our own denoising loop.

- View 1: text (+ IP-Adapter image prompt) -> image, ControlNet depth (scale 1.0) and lineart
  (0.8), classifier-free guidance 7.5.
- Later views: ControlNet inpaint + depth + lineart, guidance 2.5, IP-Adapter embedding of
  view 1, and RePaint-style latent blending: before every denoising step the latents of the
  known region (the loop's known mask eroded by ``erode_px``, then reduced to latent cells that
  are fully known) are replaced by the known image's latents noised to that step's timestep
  (``scheduler.add_noise``, same noise as the initial latents); after the last step by the
  clean latents.
- Optionally the UNet decoder activations at chosen timesteps are kept per view
  (``features[view_name]``, see :mod:`mi_pipeline.generate.hyperfeatures_hook`).

Weights are read from local folders only (``from_pretrained(..., local_files_only=True)``).
Defaults come from the environment variable ``MI_PIPELINE_MODELS=/path``::

    /path/sd15/                 Stable Diffusion 1.5, diffusers layout: unet/ vae/ text_encoder/
                                tokenizer/ scheduler/   (e.g. a copy of stable-diffusion-v1-5)
    /path/controlnet-depth/     ControlNetModel folder  (lllyasviel/control_v11f1p_sd15_depth)
    /path/controlnet-lineart/   ControlNetModel folder  (lllyasviel/control_v11p_sd15_lineart)
    /path/controlnet-inpaint/   ControlNetModel folder  (lllyasviel/control_v11p_sd15_inpaint)
    /path/ip-adapter/           optional: ip-adapter_sd15.safetensors (or .bin) and image_encoder/
                                (CLIPVisionModelWithProjection), as in h94/IP-Adapter's models/

Needs the ``diffusion`` extra (diffusers, transformers).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from torch.nn import functional as F

from mi_pipeline.generate.conditions import depth_control, lineart_control
from mi_pipeline.generate.hyperfeatures_hook import DecoderFeatureHook
from mi_pipeline.generate.protocol import ViewConditions
from mi_pipeline.optional import require
from mi_pipeline.registry import GENERATORS

if TYPE_CHECKING:
    from mi_pipeline.configs import GenerateConfig
    from mi_pipeline.scene.mesh import Scene

log = logging.getLogger(__name__)

MODELS_ENV = "MI_PIPELINE_MODELS"
# Config key -> (subfolder of MI_PIPELINE_MODELS, what it holds, for error messages).
MODEL_FOLDERS: dict[str, tuple[str, str]] = {
    "model_dir": ("sd15", "Stable Diffusion 1.5"),
    "controlnet_depth": ("controlnet-depth", "ControlNet v1.1 depth"),
    "controlnet_lineart": ("controlnet-lineart", "ControlNet v1.1 lineart"),
    "controlnet_inpaint": ("controlnet-inpaint", "ControlNet v1.1 inpaint"),
    "ip_adapter": ("ip-adapter", "IP-Adapter"),
}
SD15_PARTS = ("unet", "vae", "text_encoder", "tokenizer", "scheduler")
IP_ADAPTER_WEIGHTS = ("ip-adapter_sd15.safetensors", "ip-adapter_sd15.bin")
SCHEDULERS = ("ddim", "unipc")
# Hyperfeatures with ``hyperfeatures=True``: this many timesteps spread over the schedule (Luo et al.).
DEFAULT_HF_TIMESTEPS = 11
# CLIP image normalisation (OpenAI CLIP, used by IP-Adapter's image encoder).
CLIP_MEAN = (0.48145466, 0.4578275, 0.40821073)
CLIP_STD = (0.26862954, 0.26130258, 0.27577711)


def _missing(key: str, folder: Path, detail: str) -> FileNotFoundError:
    """One-line error naming the missing model, its folder and how to provide it."""
    sub, what = MODEL_FOLDERS[key]
    return FileNotFoundError(f"{what} weights not found at {folder} ({detail}): put a diffusers-format copy there, "
                             f"pass {key}=DIR or set {MODELS_ENV}=/path with {sub}/ inside")


def model_folder(key: str, path: str | Path | None) -> Path | None:
    """The folder of model ``key`` (a :data:`MODEL_FOLDERS` key): ``path``, else $MI_PIPELINE_MODELS/<sub>, else None."""
    if path is not None:
        return Path(path)
    root = os.environ.get(MODELS_ENV)
    return Path(root) / MODEL_FOLDERS[key][0] if root else None


def _require_folder(key: str, path: str | Path | None, files: Sequence[str] = ("config.json",)) -> Path:
    """The folder of a required model; FileNotFoundError (one line) when unset or incomplete."""
    folder = model_folder(key, path)
    if folder is None:
        sub, what = MODEL_FOLDERS[key]
        raise FileNotFoundError(f"{what} weights not configured: pass {key}=DIR "
                                f"or set {MODELS_ENV}=/path with {sub}/ inside")
    if not folder.is_dir():
        raise _missing(key, folder, "no such folder")
    for f in files:
        if not (folder / f).exists():
            raise _missing(key, folder, f"no {f}")
    return folder


def _torch_dtype(dtype: str | torch.dtype | None, device: str) -> torch.dtype:
    if dtype is None:
        return torch.float16 if device.startswith("cuda") else torch.float32
    return getattr(torch, dtype) if isinstance(dtype, str) else dtype


def _to_tensor(img: np.ndarray) -> torch.Tensor:
    """(H, W) or (H, W, C) numpy -> (1, C, H, W) float32."""
    a = np.asarray(img, dtype=np.float32)
    return torch.from_numpy(np.ascontiguousarray(a if a.ndim == 3 else a[..., None])).permute(2, 0, 1)[None]


def _resize(x: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """(B, C, H, W) -> (B, C, *size), bilinear with antialiasing."""
    if tuple(x.shape[-2:]) == tuple(size):
        return x
    return F.interpolate(x, size=size, mode="bilinear", antialias=True, align_corners=False)


@dataclass
class DiffusionModels:
    """The networks the generator runs, already loaded (from folders or built in code).

    Attributes:
        unet, vae, text_encoder, tokenizer, scheduler: Stable Diffusion 1.5's components.
        controlnet_depth, controlnet_lineart, controlnet_inpaint: the three ControlNets.
        image_encoder: IP-Adapter's CLIP image encoder, or None; when given, the UNet must
            already carry IP-Adapter's attention processors (:func:`load_models` installs them).
    """

    unet: Any
    vae: Any
    text_encoder: Any
    tokenizer: Any
    scheduler: Any
    controlnet_depth: Any
    controlnet_lineart: Any
    controlnet_inpaint: Any
    image_encoder: Any | None = None


def _ip_adapter_folder(path: str | Path | None) -> Path | None:
    """The IP-Adapter folder to load: required when given, used when the default exists, else None."""
    if path is not None:
        folder = Path(path)
        if not (folder / "image_encoder" / "config.json").is_file():
            raise _missing("ip_adapter", folder, "no image_encoder/config.json")
        if not any((folder / w).is_file() for w in IP_ADAPTER_WEIGHTS):
            raise _missing("ip_adapter", folder, f"no {' or '.join(IP_ADAPTER_WEIGHTS)}")
        return folder
    default = model_folder("ip_adapter", None)
    if default is not None and default.is_dir():
        return _ip_adapter_folder(default)
    log.info("diffusers generator: no IP-Adapter folder configured (ip_adapter=DIR or $%s/ip-adapter); "
             "conditioning on the text prompt only", MODELS_ENV)
    return None


def _install_ip_adapter(unet: Any, folder: Path, dtype: torch.dtype) -> Any:
    """Install IP-Adapter's attention processors and image projection in ``unet``; return its image encoder."""
    from transformers import CLIPVisionModelWithProjection

    weights = next(folder / w for w in IP_ADAPTER_WEIGHTS if (folder / w).is_file())
    if weights.suffix == ".safetensors":
        from safetensors.torch import load_file

        flat = load_file(str(weights))
        # The safetensors layout flattens {"image_proj": ..., "ip_adapter": ...} into prefixed keys.
        state = {part: {k[len(part) + 1:]: v for k, v in flat.items() if k.startswith(part + ".")}
                 for part in ("image_proj", "ip_adapter")}
    else:
        state = torch.load(str(weights), map_location="cpu", weights_only=True)
    # A private diffusers method (no public one loads IP-Adapter into a bare UNet); pinned in pyproject.
    unet._load_ip_adapter_weights([state], low_cpu_mem_usage=False)
    return CLIPVisionModelWithProjection.from_pretrained(str(folder / "image_encoder"), local_files_only=True,
                                                         torch_dtype=dtype).eval()


def load_models(
    model_dir: str | Path | None = None,
    controlnet_depth: str | Path | None = None,
    controlnet_lineart: str | Path | None = None,
    controlnet_inpaint: str | Path | None = None,
    ip_adapter: str | Path | None = None,
    scheduler: str = "ddim",
    dtype: torch.dtype = torch.float32,
) -> DiffusionModels:
    """Load every component from local folders only (defaults under $MI_PIPELINE_MODELS, see the module docstring).

    Raises ImportError naming the extra when diffusers is missing, FileNotFoundError (one line
    saying where the weights go) when a folder is missing, ValueError for an unknown scheduler.
    """
    if scheduler not in SCHEDULERS:
        raise ValueError(f"unknown scheduler '{scheduler}' (have: {', '.join(SCHEDULERS)})")
    d = require("diffusers", "diffusion", "the diffusers generator", also=("transformers",))
    from transformers import CLIPTextModel, CLIPTokenizer

    sd = _require_folder("model_dir", model_dir, [f"{p}/" for p in SD15_PARTS] + ["unet/config.json"])
    cn = [_require_folder(k, p) for k, p in (("controlnet_depth", controlnet_depth),
                                             ("controlnet_lineart", controlnet_lineart),
                                             ("controlnet_inpaint", controlnet_inpaint))]
    ip_folder = _ip_adapter_folder(ip_adapter)
    load = {"local_files_only": True, "torch_dtype": dtype}
    unet = d.UNet2DConditionModel.from_pretrained(str(sd / "unet"), **load)
    sched_cls = d.DDIMScheduler if scheduler == "ddim" else d.UniPCMultistepScheduler
    return DiffusionModels(
        unet=unet,
        vae=d.AutoencoderKL.from_pretrained(str(sd / "vae"), **load),
        text_encoder=CLIPTextModel.from_pretrained(str(sd / "text_encoder"), **load),
        tokenizer=CLIPTokenizer.from_pretrained(str(sd / "tokenizer"), local_files_only=True),
        scheduler=sched_cls.from_pretrained(str(sd), subfolder="scheduler", local_files_only=True),
        controlnet_depth=d.ControlNetModel.from_pretrained(str(cn[0]), **load),
        controlnet_lineart=d.ControlNetModel.from_pretrained(str(cn[1]), **load),
        controlnet_inpaint=d.ControlNetModel.from_pretrained(str(cn[2]), **load),
        image_encoder=_install_ip_adapter(unet, ip_folder, dtype) if ip_folder is not None else None,
    )


@GENERATORS.register("diffusers", extra="diffusion",
                     summary="Stable Diffusion 1.5 + ControlNet depth/lineart/inpaint, from local weights")
class DiffusersGenerator:
    """Stable Diffusion 1.5 + ControlNet v1.1 view generator (see the module docstring).

    Args:
        models: the loaded networks (:func:`load_models`, or :meth:`from_folders` to load and build).
        prompt: text prompt of every view.
        image_prompt: PNG path or (H, W, 3) sRGB image for IP-Adapter on view 1 (needs an IP-Adapter
            image encoder; later views use the generated view 1 as their IP-Adapter image).
        seed: view i starts from the noise of seed ``seed + i``.
        steps: denoising steps per view.
        size: generation resolution (pixels of the longer side); views are resized to it and back.
        device: torch device the models are moved to; default cuda when available, else cpu.
        hyperfeatures: False, True (the UNet decoder maps at 11 timesteps spread over the
            schedule, or every step when fewer), or the scheduler timesteps (0-999) to capture
            (each mapped to the nearest step of the schedule).
        negative_prompt: the unconditional text of classifier-free guidance.
        guidance_first, guidance_inpaint: classifier-free guidance of view 1 / later views.
        depth_scale, lineart_scale, inpaint_scale: ControlNet conditioning scales.
        ip_adapter_scale: weight of the IP-Adapter image tokens.
        erode_px: erosion of the known region before latent blending (pixels at generation size).
    """

    name = "diffusers"

    def __init__(
        self,
        models: DiffusionModels,
        prompt: str = "",
        image_prompt: str | Path | np.ndarray | None = None,
        seed: int = 0,
        steps: int = 30,
        size: int = 512,
        device: str | None = None,
        hyperfeatures: bool | Sequence[int] = False,
        negative_prompt: str = "",
        guidance_first: float = 7.5,
        guidance_inpaint: float = 2.5,
        depth_scale: float = 1.0,
        lineart_scale: float = 0.8,
        inpaint_scale: float = 1.0,
        ip_adapter_scale: float = 1.0,
        erode_px: int = 10,
    ) -> None:
        d = require("diffusers", "diffusion", "the diffusers generator", also=("transformers",))
        self.prompt, self.seed, self.steps, self.size = prompt, seed, steps, size
        self.device = device or ("cuda" if torch.cuda.is_available() else "cpu")
        self.dtype = models.unet.dtype
        self.guidance_first, self.guidance_inpaint = guidance_first, guidance_inpaint
        self.depth_scale, self.lineart_scale, self.inpaint_scale = depth_scale, lineart_scale, inpaint_scale
        self.ip_adapter_scale, self.erode_px = ip_adapter_scale, erode_px
        self.hyperfeatures = hyperfeatures
        self.unet, self.vae, self.scheduler = models.unet, models.vae, models.scheduler
        self.cn_depth, self.cn_lineart, self.cn_inpaint = (models.controlnet_depth, models.controlnet_lineart,
                                                           models.controlnet_inpaint)
        self._multi_first = d.MultiControlNetModel([self.cn_depth, self.cn_lineart])
        self._multi_inpaint = d.MultiControlNetModel([self.cn_inpaint, self.cn_depth, self.cn_lineart])
        self.image_encoder = models.image_encoder
        for m in (self.unet, self.vae, models.text_encoder, self._multi_first, self._multi_inpaint, self.image_encoder):
            if m is not None:
                m.to(self.device).eval()

        # Image size multiple: the VAE's downsampling times the UNet's.
        self.vae_factor = 2 ** (len(self.vae.config.block_out_channels) - 1)
        self.multiple = self.vae_factor * 2 ** (len(self.unet.config.block_out_channels) - 1)
        # Text embeddings once: [negative, prompt], (2, L, D).
        tok = models.tokenizer
        with torch.no_grad():
            ids = tok([negative_prompt, prompt], padding="max_length", max_length=tok.model_max_length,
                      truncation=True, return_tensors="pt").input_ids
            self._text = models.text_encoder(ids.to(self.device))[0].to(self.dtype)
        self._image_prompt = self._read_image_prompt(image_prompt)
        self._reference: np.ndarray | None = None
        self._hook = DecoderFeatureHook(self.unet) if hyperfeatures is not False else None
        self.decoder_channels: tuple[int, ...] = self._hook.channels if self._hook else ()
        self.features: dict[str, list[torch.Tensor]] = {}
        self.feature_timesteps: dict[str, list[int]] = {}

    @classmethod
    def from_folders(
        cls,
        model_dir: str | Path | None = None,
        controlnet_depth: str | Path | None = None,
        controlnet_lineart: str | Path | None = None,
        controlnet_inpaint: str | Path | None = None,
        ip_adapter: str | Path | None = None,
        scheduler: str = "ddim",
        dtype: str | torch.dtype | None = None,
        device: str | None = None,
        **settings: Any,
    ) -> DiffusersGenerator:
        """Load the models with :func:`load_models` (``dtype`` default: float16 on CUDA, else float32) and build."""
        device = device or ("cuda" if torch.cuda.is_available() else "cpu")
        models = load_models(model_dir, controlnet_depth, controlnet_lineart, controlnet_inpaint, ip_adapter, scheduler,
                             _torch_dtype(dtype, device))
        return cls(models, device=device, **settings)

    @classmethod
    def from_config(cls, cfg: GenerateConfig, scene: Scene) -> DiffusersGenerator:
        """The generator of ``cfg`` (models loaded from the configured local folders)."""
        d = cfg.diffusers
        return cls.from_folders(model_dir=d.model_dir, device=d.device, prompt=cfg.prompt, image_prompt=cfg.image_prompt,
                                seed=cfg.seed, steps=d.steps, hyperfeatures=d.hyperfeatures)

    def save_view(self, view: ViewConditions, folder: Path) -> None:
        """hyperfeatures.safetensors: the view's UNet decoder features, when they were kept."""
        from mi_pipeline.generate.hyperfeatures_hook import save_hyperfeatures

        name = view.camera.name
        if self.features.get(name):
            save_hyperfeatures(folder / "hyperfeatures.safetensors", self.features[name], self.feature_timesteps[name],
                               len(self.decoder_channels))

    def save_run(self, folder: Path) -> None:
        """No run-level files."""

    # Image prompt -------------------------------------------------------------------------

    def _read_image_prompt(self, image_prompt: str | Path | np.ndarray | None) -> np.ndarray | None:
        if image_prompt is None:
            return None
        if self.image_encoder is None:
            log.warning("diffusers generator: the image prompt is ignored, no IP-Adapter folder is configured")
            return None
        if isinstance(image_prompt, np.ndarray):
            return image_prompt[..., :3].astype(np.float32)
        from mi_pipeline.io.images import read_rgb

        return read_rgb(image_prompt)

    # Conditioning -------------------------------------------------------------------------

    def _gen_size(self, h: int, w: int) -> tuple[int, int]:
        """Generation (height, width): the longer side scaled to ``size``, both rounded to ``multiple``."""
        k = self.size / max(h, w)
        m = self.multiple
        return max(m, round(h * k / m) * m), max(m, round(w * k / m) * m)

    def _control(self, img: np.ndarray | torch.Tensor, size: tuple[int, int], cfg: bool) -> torch.Tensor:
        """(H, W, 3) or (1, 3, H, W) control image -> (B, 3, *size) on the device, B = 2 under guidance."""
        t = _resize(img if torch.is_tensor(img) else _to_tensor(img), size).to(self.device, self.dtype)
        return torch.cat([t, t]) if cfg else t

    def _image_embeds(self, image: np.ndarray | None, cfg: bool) -> list[torch.Tensor] | None:
        """IP-Adapter image tokens input: [(B, 1, D)] with [zeros, embedding] under guidance; None without IP-Adapter.

        Without an image the embedding is zero and the IP-Adapter scale is set to 0 (skipped).
        """
        if self.image_encoder is None:
            return None
        dim = self.image_encoder.config.projection_dim
        if image is None:
            self._set_ip_scale(0.0)
            e = torch.zeros(1, dim, device=self.device, dtype=self.dtype)
        else:
            self._set_ip_scale(self.ip_adapter_scale)
            s = self.image_encoder.config.image_size
            x = _to_tensor(image)
            # CLIP preprocessing: shorter side to s (bicubic), centre crop s x s, normalise.
            k = s / min(x.shape[-2:])
            x = F.interpolate(x, size=(max(s, round(x.shape[-2] * k)), max(s, round(x.shape[-1] * k))),
                              mode="bicubic", antialias=True, align_corners=False).clamp(0, 1)
            top, left = (x.shape[-2] - s) // 2, (x.shape[-1] - s) // 2
            x = x[..., top:top + s, left:left + s]
            x = (x - torch.tensor(CLIP_MEAN).view(1, 3, 1, 1)) / torch.tensor(CLIP_STD).view(1, 3, 1, 1)
            e = self.image_encoder(x.to(self.device, self.dtype)).image_embeds
        e = e[:, None]
        return [torch.cat([torch.zeros_like(e), e]) if cfg else e]

    def _set_ip_scale(self, scale: float) -> None:
        for p in self.unet.attn_processors.values():
            if hasattr(p, "to_k_ip"):
                p.scale = [scale] * len(p.scale)

    def _capture_steps(self, timesteps: torch.Tensor) -> list[int]:
        """Indices of the denoising steps whose decoder maps are kept, ascending."""
        n = len(timesteps)
        if self.hyperfeatures is False:
            return []
        if self.hyperfeatures is True:
            return sorted({int(i) for i in np.linspace(0, n - 1, min(DEFAULT_HF_TIMESTEPS, n)).round()})
        ts = timesteps.cpu().numpy().astype(np.int64)
        idx = [int(np.abs(ts - int(t)).argmin()) for t in self.hyperfeatures]
        if len(set(idx)) != len(idx):
            raise ValueError(f"hyperfeature timesteps {list(self.hyperfeatures)} do not fall on distinct steps of "
                             f"the {n}-step schedule {ts.tolist()}: use fewer timesteps or more steps")
        return sorted(idx)

    # Denoising ----------------------------------------------------------------------------

    @torch.no_grad()
    def _generate(
        self,
        view: ViewConditions,
        controls: list[torch.Tensor],
        controlnet: Any,
        scales: list[float],
        guidance: float,
        ip_image: np.ndarray | None,
        known: tuple[torch.Tensor, torch.Tensor] | None,
        size: tuple[int, int],
    ) -> np.ndarray:
        """Denoise one view; ``known`` = (clean latents (1, 4, h, w), known cells (1, 1, h, w) bool) to blend in.

        Returns the (H, W, 3) sRGB image at the view's size.
        """
        cfg = guidance > 1.0
        text = self._text if cfg else self._text[1:]
        ip = self._image_embeds(ip_image, cfg)
        added = {"image_embeds": ip} if ip is not None else None
        shape = (1, self.unet.config.in_channels, size[0] // self.vae_factor, size[1] // self.vae_factor)
        # Noise drawn on the CPU: the same seed gives the same images on any device.
        noise = torch.randn(shape, generator=torch.Generator("cpu").manual_seed(self.seed + view.index))
        noise = noise.to(self.device, self.dtype)
        self.scheduler.set_timesteps(self.steps, device=self.device)
        timesteps = self.scheduler.timesteps
        capture = set(self._capture_steps(timesteps))
        latents = noise * self.scheduler.init_noise_sigma
        for i, t in enumerate(timesteps):
            if known is not None:
                # RePaint-style blending: the known cells follow the known image's noised trajectory.
                latents = torch.where(known[1], self.scheduler.add_noise(known[0], noise, t.reshape(1)), latents)
            x = torch.cat([latents, latents]) if cfg else latents
            x = self.scheduler.scale_model_input(x, t)
            down, mid = controlnet(x, t, encoder_hidden_states=text, controlnet_cond=controls,
                                   conditioning_scale=scales, return_dict=False)
            with self._hook.recording(i in capture) if self._hook else nullcontext():
                eps = self.unet(x, t, encoder_hidden_states=text, down_block_additional_residuals=down,
                                mid_block_additional_residual=mid, added_cond_kwargs=added, return_dict=False)[0]
            if cfg:
                uncond, cond = eps.chunk(2)
                eps = uncond + guidance * (cond - uncond)
            latents = self.scheduler.step(eps, t, latents, return_dict=False)[0]
        if known is not None:
            latents = torch.where(known[1], known[0], latents)
        if self._hook:
            self.features[view.camera.name] = self._hook.take()
            self.feature_timesteps[view.camera.name] = [int(timesteps[i]) for i in sorted(capture)]
        image = self.vae.decode(latents / self.vae.config.scaling_factor, return_dict=False)[0]
        image = _resize((image.float().cpu() * 0.5 + 0.5).clamp(0, 1), (view.camera.height, view.camera.width))
        return image[0].permute(1, 2, 0).clamp(0, 1).numpy().astype(np.float32)

    def first(self, view: ViewConditions) -> np.ndarray:
        """View 1 from depth + lineart (+ image prompt): (H, W, 3) sRGB in [0, 1]."""
        g = view.gbuffers
        size = self._gen_size(*g.depth.shape)
        cfg = self.guidance_first > 1.0
        controls = [self._control(depth_control(g.depth), size, cfg), self._control(lineart_control(g.contour), size, cfg)]
        out = self._generate(view, controls, self._multi_first, [self.depth_scale, self.lineart_scale],
                             self.guidance_first, self._image_prompt, None, size)
        self._reference = out
        return out

    def inpaint(self, view: ViewConditions, image: np.ndarray, known: np.ndarray) -> np.ndarray:
        """Fill ``~known`` (H, W) of ``image`` (H, W, 3) sRGB: (H, W, 3) sRGB in [0, 1]."""
        g = view.gbuffers
        size = self._gen_size(*g.depth.shape)
        cfg = self.guidance_inpaint > 1.0
        known_g = _resize(_to_tensor(known.astype(np.float32)), size) > 1.0 - 1e-3
        img_g = _resize(_to_tensor(image), size).clamp(0, 1)
        # ControlNet v1.1 inpaint condition: the image in [0, 1] with the pixels to fill set to -1.
        inpaint_cond = torch.where(known_g, img_g, -1.0)
        controls = [self._control(inpaint_cond, size, cfg), self._control(depth_control(g.depth), size, cfg),
                    self._control(lineart_control(g.contour), size, cfg)]
        # Known latent cells: the known region eroded by erode_px, then only cells fully inside it.
        unknown = (~known_g).float()
        if self.erode_px > 0:
            unknown = F.max_pool2d(unknown, 2 * self.erode_px + 1, stride=1, padding=self.erode_px)
        cells = F.max_pool2d(unknown, self.vae_factor) == 0
        with torch.no_grad():
            x0 = self.vae.encode((img_g * 2 - 1).to(self.device, self.dtype)).latent_dist.mean
        x0 = x0 * self.vae.config.scaling_factor
        ip_image = self._reference if self._reference is not None else self._image_prompt
        return self._generate(view, controls, self._multi_inpaint,
                              [self.inpaint_scale, self.depth_scale, self.lineart_scale],
                              self.guidance_inpaint, ip_image, (x0, cells.to(self.device)), size)

    @property
    def feature_channels(self) -> tuple[int, ...]:
        """Channels of one view's hyperfeature list, ordered (timestep, layer), for UNetHF / the aggregator."""
        n = len(next(iter(self.feature_timesteps.values()), []))
        return self.decoder_channels * n
