"""A torch Dataset over the SVBRDF training-data format.

Format: DIR/manifest.json = {"version": 1, "res": R, "samples": [{"shard": "shard_0000.npz",
"index": i, "scene": "s0003", "split": "train" | "val" | "test"}, ...]}; each shard npz holds
arrays with a leading sample axis: rgb uint8 (N, H, W, 3) sRGB, basecolor uint8 (N, H, W, 3)
sRGB-encoded, roughness uint8 (N, H, W), metallic uint8 (N, H, W), depth float16 (N, H, W)
meters, normal float16 (N, H, W, 3) camera space, mask bool (N, H, W).

Shards are read lazily, whole, and the few most recently used are kept in memory.
"""

from __future__ import annotations

import json
from collections import OrderedDict
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from mi_pipeline.svbrdf.inputs import make_input, make_target

KEYS = ("rgb", "basecolor", "roughness", "metallic", "depth", "normal", "mask")


def read_manifest(root: str | Path) -> dict:
    """Parse DIR/manifest.json, raising ValueError (one line) when it is missing or malformed."""
    path = Path(root) / "manifest.json"
    if not path.is_file():
        raise ValueError(f"no dataset at {root}: {path} is missing (make one with `mi-pipeline dataset`)")
    manifest = json.loads(path.read_text())
    if manifest.get("version") != 1 or not isinstance(manifest.get("samples"), list):
        raise ValueError(f"{path} is not a version-1 dataset manifest")
    return manifest


class SVBRDFDataset(Dataset):
    """Samples of one split as {"input": (C, H, W) float32, "target": (5, H, W) float32, "mask": (1, H, W) bool}.

    ``input`` is :func:`mi_pipeline.svbrdf.inputs.make_input` of ``arch`` on the full image;
    ``target`` is sRGB-encoded basecolor, roughness, metallic in [0, 1]. With ``augment``, a
    sample is mirrored left-right with probability 1/2 (normals' x negated; no vertical flips:
    indoor images have a floor and a ceiling) and, with ``crop``, cropped at a random place;
    without it a crop is centred. Randomness depends on (seed, epoch, index) only: call
    :meth:`set_epoch` each epoch.
    """

    def __init__(
        self,
        root: str | Path,
        split: str | None = "train",
        arch: str = "unet-rgb",
        crop: int | None = None,
        augment: bool = False,
        seed: int = 0,
        max_cached_shards: int = 4,
    ) -> None:
        self.root = Path(root)
        manifest = read_manifest(root)
        self.res = manifest.get("res")
        self.samples = [s for s in manifest["samples"] if split is None or s.get("split") == split]
        self.arch, self.crop, self.augment, self.seed = arch, crop, augment, seed
        self.epoch = 0
        self.max_cached_shards = max(1, max_cached_shards)
        self._cache: OrderedDict[str, dict[str, np.ndarray]] = OrderedDict()

    def __len__(self) -> int:
        return len(self.samples)

    def set_epoch(self, epoch: int) -> None:
        """Select the augmentation draws of ``epoch``."""
        self.epoch = epoch

    def _shard(self, name: str) -> dict[str, np.ndarray]:
        if name in self._cache:
            self._cache.move_to_end(name)
            return self._cache[name]
        path = self.root / name
        if not path.is_file():
            raise ValueError(f"dataset shard {path} listed in the manifest is missing")
        with np.load(path) as z:
            missing = [k for k in KEYS if k not in z.files]
            if missing:
                raise ValueError(f"dataset shard {path} lacks arrays: {', '.join(missing)}")
            arrays = {k: z[k] for k in KEYS}
        self._cache[name] = arrays
        while len(self._cache) > self.max_cached_shards:
            self._cache.popitem(last=False)
        return arrays

    def raw(self, i: int) -> dict[str, np.ndarray]:
        """Sample ``i``'s arrays as stored (one (H, W, ...) slice of each shard array)."""
        s = self.samples[i]
        shard = self._shard(s["shard"])
        return {k: shard[k][s["index"]] for k in KEYS}

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        r = self.raw(i)
        rng = np.random.default_rng([self.seed, self.epoch, i])
        rgb, depth = r["rgb"], r["depth"].astype(np.float32)
        normal, mask = r["normal"].astype(np.float32), r["mask"].astype(bool)
        target = make_target(r["basecolor"], r["roughness"], r["metallic"])
        if self.augment and rng.random() < 0.5:
            # A left-right mirror flips the camera-space x axis of the normals.
            rgb, depth, mask = rgb[:, ::-1], depth[:, ::-1], mask[:, ::-1]
            normal = normal[:, ::-1] * np.array([-1.0, 1.0, 1.0], np.float32)
            target = target[:, :, ::-1]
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
