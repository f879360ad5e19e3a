"""Dataset shards and manifest on disk (the format `torch_dataset.py` reads).

DIR/manifest.json = {"version": 1, "res": R, "samples": [{"shard", "index", "scene", "split"}]};
DIR/shard_NNNN.npz holds one scene's views with a leading sample axis (see SHARD_DTYPES).
Shards are written byte-for-byte reproducibly (fixed zip timestamps) through a temporary
file and a rename, so a crash never leaves a partial shard.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
import zlib
from pathlib import Path

import numpy as np

SHARD_DTYPES: dict[str, np.dtype] = {
    "rgb": np.dtype(np.uint8),        # (N, H, W, 3) sRGB, tonemapped
    "basecolor": np.dtype(np.uint8),  # (N, H, W, 3) sRGB-encoded
    "roughness": np.dtype(np.uint8),  # (N, H, W) perceptual roughness * 255
    "metallic": np.dtype(np.uint8),   # (N, H, W) * 255
    "depth": np.dtype(np.float16),    # (N, H, W) camera z, meters; 0 where no surface
    "normal": np.dtype(np.float16),   # (N, H, W, 3) camera-space (+x left, +y up, +z forward)
    "mask": np.dtype(bool),           # (N, H, W) surface coverage
    "hdr": np.dtype(np.float16),      # (N, H, W, 3) linear radiance before tonemapping
}
_EPOCH = (1980, 1, 1, 0, 0, 0)


def shard_name(index: int) -> str:
    """File name of scene ``index``'s shard."""
    return f"shard_{index:04d}.npz"


def scene_name(index: int) -> str:
    """Name of scene ``index`` in the manifest ("s0003")."""
    return f"s{index:04d}"


def split_of(index: int) -> str:
    """train / val / test (80 / 10 / 10) from a hash of the scene index (independent of the seed)."""
    h = zlib.crc32(scene_name(index).encode()) % 10
    return "val" if h == 8 else "test" if h == 9 else "train"


def write_shard(path: str | Path, arrays: dict[str, np.ndarray]) -> None:
    """Write ``arrays`` (the keys of SHARD_DTYPES, same leading length) as an npz, atomically."""
    path = Path(path)
    n = {len(a) for a in arrays.values()}
    if set(arrays) - set(SHARD_DTYPES) or len(n) != 1:
        raise ValueError(f"shard arrays must be among {', '.join(SHARD_DTYPES)} with one leading length")
    tmp = path.with_name(path.name + ".tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for key in sorted(arrays):
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.ascontiguousarray(arrays[key], SHARD_DTYPES[key]), allow_pickle=False)
            info = zipfile.ZipInfo(f"{key}.npy", date_time=_EPOCH)
            info.compress_type = zipfile.ZIP_DEFLATED
            z.writestr(info, buf.getvalue())
    os.replace(tmp, path)


def shard_length(path: str | Path) -> int:
    """Number of samples in a shard (from its mask array's header)."""
    with zipfile.ZipFile(path) as z, z.open("mask.npy") as f:
        version = np.lib.format.read_magic(f)
        read = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
        shape = read(f)[0]
    return int(shape[0])


def write_manifest(root: str | Path, res: int, scenes: int) -> dict:
    """Rebuild DIR/manifest.json from the shards of scenes 0..scenes-1 present; returns it."""
    root = Path(root)
    samples = []
    for i in range(scenes):
        path = root / shard_name(i)
        if path.is_file():
            samples += [{"shard": path.name, "index": k, "scene": scene_name(i), "split": split_of(i)}
                        for k in range(shard_length(path))]
    manifest = {"version": 1, "res": int(res), "samples": samples}
    tmp = root / "manifest.json.tmp"
    tmp.write_text(json.dumps(manifest, indent=1))
    os.replace(tmp, root / "manifest.json")
    return manifest
