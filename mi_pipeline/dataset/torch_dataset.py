"""Torch Datasets over the standard layout: single views (SVBRDFDataset) and k-view groups (MultiViewDataset).

They read ``DIR/dataset.json`` (the scenes and their splits, see `generate.py`) and each
scene through its training cache (`cache.py`, built on first use), keeping the few most
recently used scenes in memory.
"""

from __future__ import annotations

import json
from collections import OrderedDict
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch
from torch.utils.data import Dataset

from mi_pipeline.dataset.cache import load_scene
from mi_pipeline.dataset.generate import read_index
from mi_pipeline.dataset.layout import read_transforms
from mi_pipeline.io.scene_files import read_part_categories
from mi_pipeline.svbrdf.inputs import make_input, make_target

if TYPE_CHECKING:
    from mi_pipeline.svbrdf.predictors import ViewInput

KEYS = ("rgb", "basecolor", "roughness", "metallic", "depth", "normal", "mask", "part")


def hue_rotation(angle: float) -> np.ndarray:
    """(3, 3) float32 rotation of RGB about the grey axis (1, 1, 1) by ``angle`` radians.

    Greys stay grey and luma changes little, so white highlights and shading keep their
    values while every hue turns: applied alike to an image and its basecolor, it keeps
    image = basecolor x shading wherever the light is uncoloured.
    """
    k = np.full(3, 1.0 / np.sqrt(3.0))
    cross = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    rot = np.cos(angle) * np.eye(3) + np.sin(angle) * cross + (1.0 - np.cos(angle)) * np.outer(k, k)
    return rot.astype(np.float32)


class _Scenes:
    """A small LRU of scenes' cache arrays."""

    def __init__(self, root: Path, size: int) -> None:
        self.root, self.size = root, max(1, size)
        self.cache: OrderedDict[str, dict[str, np.ndarray]] = OrderedDict()

    def __call__(self, scene_id: str) -> dict[str, np.ndarray]:
        if scene_id in self.cache:
            self.cache.move_to_end(scene_id)
            return self.cache[scene_id]
        arrays = load_scene(self.root, scene_id)
        self.cache[scene_id] = arrays
        while len(self.cache) > self.size:
            self.cache.popitem(last=False)
        return arrays


class SVBRDFDataset(Dataset):
    """Single views of one split as {"input": (C, H, W) float32, "target": (5, H, W) float32, "mask": (1, H, W) bool}.

    ``input`` is :func:`mi_pipeline.svbrdf.inputs.make_input` of ``arch`` on the full image;
    ``target`` is sRGB-encoded basecolor, roughness, metallic in [0, 1]. With ``augment``, a
    sample is mirrored left-right with probability 1/2 (normals' x negated; no vertical flips:
    indoor images have a floor and a ceiling), with ``crop``, cropped at a random place
    (without it a crop is centred), and with probability ``hue`` its image and basecolor
    target turn by one uniform random angle about the grey axis (:func:`hue_rotation`), so
    a material's colour stops telling its roughness or metal. Randomness depends on (seed,
    epoch, index) only: call :meth:`set_epoch` each epoch.
    """

    def __init__(
        self,
        root: str | Path,
        split: str | None = "train",
        arch: str = "unet-rgb",
        crop: int | None = None,
        augment: bool = False,
        seed: int = 0,
        max_cached_scenes: int = 8,
        hue: float = 0.0,
    ) -> None:
        if not 0.0 <= hue <= 1.0:
            raise ValueError(f"hue must be a probability in [0, 1], got {hue}")
        self.root = Path(root)
        index = read_index(root)
        self.res = tuple(index["res"])
        self.scenes = [s for s in index["scenes"] if split is None or s["split"] == split]
        self.samples = [(s["id"], k) for s in self.scenes for k in range(s["frames"])]
        self.arch, self.crop, self.augment, self.seed, self.hue = arch, crop, augment, seed, hue
        self.epoch = 0
        self._scenes = _Scenes(self.root, max_cached_scenes)
        self._categories: dict[str, tuple[str, ...]] = {}

    def __len__(self) -> int:
        return len(self.samples)

    def set_epoch(self, epoch: int) -> None:
        """Select the augmentation draws of ``epoch``."""
        self.epoch = epoch

    def prepare(self) -> None:
        """Build the training cache of every scene of the split now (before workers are forked)."""
        for s in self.scenes:
            load_scene(self.root, s["id"])

    def raw(self, i: int) -> dict[str, np.ndarray]:
        """Sample ``i``'s arrays as cached (:data:`~mi_pipeline.dataset.cache.CACHE_DTYPES`, one frame)."""
        scene, k = self.samples[i]
        arrays = self._scenes(scene)
        return {key: arrays[key][k] for key in KEYS}

    def view(self, i: int) -> ViewInput:
        """Sample ``i`` as a predictor reads a view, with its ground-truth maps as ``gt``
        (basecolor decoded to linear, roughness and metallic in [0, 1]) and its scene's part
        categories, named ``<scene>-<frame>``."""
        from mi_pipeline.io.images import srgb_to_linear
        from mi_pipeline.svbrdf.predictors import ViewInput

        r = self.raw(i)
        gt = {"basecolor": srgb_to_linear(r["basecolor"] / 255.0), "roughness": r["roughness"] / 255.0,
              "metallic": r["metallic"] / 255.0}
        scene, k = self.samples[i]
        if scene not in self._categories:
            self._categories[scene] = read_part_categories(self.root / scene)
        return ViewInput(r["rgb"] / 255.0, r["depth"].astype(np.float32), r["normal"].astype(np.float32),
                         r["mask"].astype(bool), gt, name=f"{scene}-{k}",
                         parts=r["part"].astype(np.int64), categories=self._categories[scene])

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        return self.item(self.raw(i), np.random.default_rng([self.seed, self.epoch, i]))

    def item(self, r: dict[str, np.ndarray], rng: np.random.Generator) -> dict[str, torch.Tensor]:
        """One training sample from a frame's cache arrays, with ``rng``'s augmentation draws."""
        rgb, depth = r["rgb"], r["depth"].astype(np.float32)
        normal, mask = r["normal"].astype(np.float32), r["mask"].astype(bool)
        target = make_target(r["basecolor"], r["roughness"], r["metallic"])
        if self.augment and rng.random() < 0.5:
            # A left-right mirror flips the camera-space x axis of the normals.
            rgb, depth, mask = rgb[:, ::-1], depth[:, ::-1], mask[:, ::-1]
            normal = normal[:, ::-1] * np.array([-1.0, 1.0, 1.0], np.float32)
            target = target[:, :, ::-1]
        # Drawn only when hue > 0, so hue = 0 keeps the stream of flips and crops.
        if self.augment and self.hue > 0 and rng.random() < self.hue:
            rot = hue_rotation(rng.uniform(0.0, 2.0 * np.pi))
            rgb = np.clip((rgb.astype(np.float32) / 255.0) @ rot.T, 0.0, 1.0)
            target = target.copy()
            target[:3] = np.clip(np.einsum("ij,jhw->ihw", rot, target[:3]), 0.0, 1.0)
        x = make_input(rgb, depth, normal, self.arch, mask)
        m = mask[None]
        if self.crop is not None:
            h, w = mask.shape
            c = min(self.crop, h, w)
            top = int(rng.integers(0, h - c + 1)) if self.augment else (h - c) // 2
            left = int(rng.integers(0, w - c + 1)) if self.augment else (w - c) // 2
            x, target, m = (a[:, top : top + c, left : left + c] for a in (x, target, m))
        return {
            "input": torch.from_numpy(np.ascontiguousarray(x)),
            "target": torch.from_numpy(np.ascontiguousarray(target)),
            "mask": torch.from_numpy(np.ascontiguousarray(m)),
        }


class MultiViewDataset(Dataset):
    """Groups of ``k`` consecutive frames of one scene, with their cameras, for multi-view models.

    Item: {"input": (k, C, H, W) float32, "target": (k, 5, H, W), "mask": (k, 1, H, W) bool,
    "depth": (k, H, W) float32 camera z in metres, "to_world": (k, 4, 4) float64 Mitsuba
    camera-to-world (+x left, +y up, +z forward), "intrinsics": (k, 3, 3) float64 K in pixels
    (pixel centres at half-integers)}. Group g of a scene of F frames is frames g..g+k-1
    (stride ``stride``); no augmentation, so the cameras stay true to the pixels.
    """

    def __init__(self, root: str | Path, split: str | None = "train", k: int = 2, arch: str = "unet-rgb",
                 stride: int = 1, max_cached_scenes: int = 8) -> None:
        if k < 1 or stride < 1:
            raise ValueError(f"MultiViewDataset: k and stride must be >= 1, got {k}, {stride}")
        self.views = SVBRDFDataset(root, split, arch, max_cached_scenes=max_cached_scenes)
        self.k = k
        self.groups = [(s["id"], g) for s in self.views.scenes for g in range(0, s["frames"] - k + 1, stride)]
        self._cams: dict[str, list] = {}

    def __len__(self) -> int:
        return len(self.groups)

    def cameras(self, scene_id: str) -> list:
        """The frames' cameras of one scene (from its transforms.json)."""
        if scene_id not in self._cams:
            self._cams[scene_id] = read_transforms(self.views.root / scene_id)[1]
        return self._cams[scene_id]

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        scene, g = self.groups[i]
        arrays = self.views._scenes(scene)
        frames = range(g, g + self.k)
        items = [self.views.item({key: arrays[key][f] for key in KEYS}, np.random.default_rng(0)) for f in frames]
        cams = [self.cameras(scene)[f] for f in frames]
        out = {key: torch.stack([it[key] for it in items]) for key in items[0]}
        out["depth"] = torch.from_numpy(np.stack([arrays["depth"][f].astype(np.float32) for f in frames]))
        out["to_world"] = torch.from_numpy(np.stack([c.to_world for c in cams]))
        out["intrinsics"] = torch.from_numpy(np.stack([c.intrinsics() for c in cams]))
        return out
