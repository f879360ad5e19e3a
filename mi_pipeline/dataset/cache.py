"""The training cache of a dataset in the standard layout: one npz of compact arrays per scene.

Decoding a frame's PNG and EXR files costs more than a training step can wait for, so the
first read of a scene decodes all its frames once into ``ROOT/.cache/<scene_id>-<crc>.npz``
(``crc`` of its transforms.json, so a re-rendered scene gets a new cache) and later reads
load that. Arrays have a leading frame axis, keys and dtypes of :data:`CACHE_DTYPES`. Files
are written byte-for-byte reproducibly (fixed zip timestamps) through a temporary file and
a rename, so concurrent readers (DataLoader workers) never see a partial one.
"""

from __future__ import annotations

import io
import os
import zipfile
import zlib
from pathlib import Path

import numpy as np

from mi_pipeline.dataset.layout import TRANSFORMS, read_frame, read_transforms

CACHE_DTYPES: dict[str, np.dtype] = {
    "rgb": np.dtype(np.uint8),        # (N, H, W, 3) sRGB display image
    "basecolor": np.dtype(np.uint8),  # (N, H, W, 3) sRGB-encoded
    "roughness": np.dtype(np.uint8),  # (N, H, W) perceptual roughness * 255
    "metallic": np.dtype(np.uint8),   # (N, H, W) * 255
    "depth": np.dtype(np.float16),    # (N, H, W) camera z, meters; 0 where no surface
    "normal": np.dtype(np.float16),   # (N, H, W, 3) camera space (+x left, +y up, +z forward)
    "mask": np.dtype(bool),           # (N, H, W) surface coverage
    "part": np.dtype(np.uint16),      # (N, H, W) part id (parts.json), 0 where no surface
}
_EPOCH = (1980, 1, 1, 0, 0, 0)


def write_npz(path: str | Path, arrays: dict[str, np.ndarray]) -> None:
    """Write ``arrays`` (keys of CACHE_DTYPES, one leading length) as a reproducible npz, atomically."""
    path = Path(path)
    n = {len(a) for a in arrays.values()}
    if set(arrays) - set(CACHE_DTYPES) or len(n) != 1:
        raise ValueError(f"cache arrays must be among {', '.join(CACHE_DTYPES)} with one leading length")
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for key in sorted(arrays):
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.ascontiguousarray(arrays[key], CACHE_DTYPES[key]), allow_pickle=False)
            info = zipfile.ZipInfo(f"{key}.npy", date_time=_EPOCH)
            info.compress_type = zipfile.ZIP_DEFLATED
            z.writestr(info, buf.getvalue())
    os.replace(tmp, path)


def decode_scene(folder: str | Path) -> dict[str, np.ndarray]:
    """The cache arrays of one scene folder, decoded from its frame files."""
    from mi_pipeline.dataset.rooms import to_camera_space
    from mi_pipeline.io.images import linear_to_srgb, to_uint8

    doc, cams = read_transforms(folder)
    out: dict[str, list[np.ndarray]] = {k: [] for k in CACHE_DTYPES}
    for entry, cam in zip(doc["frames"], cams):
        f = read_frame(folder, entry, cam)
        out["rgb"].append(to_uint8(f.rgb))
        out["basecolor"].append(to_uint8(linear_to_srgb(f.basecolor)))
        out["roughness"].append(to_uint8(f.roughness))
        out["metallic"].append(to_uint8(f.metallic))
        out["depth"].append(f.depth)
        out["normal"].append(np.where(f.mask[..., None], to_camera_space(f.normal, cam), 0.0))
        out["mask"].append(f.mask)
        out["part"].append(f.part)
    return {k: np.stack(v).astype(CACHE_DTYPES[k]) for k, v in out.items()}


def cache_path(root: str | Path, scene_id: str) -> Path:
    """Where scene ``scene_id``'s cache lives (named after its transforms.json's CRC-32)."""
    crc = zlib.crc32((Path(root) / scene_id / TRANSFORMS).read_bytes())
    return Path(root) / ".cache" / f"{scene_id}-{crc:08x}.npz"


def load_scene(root: str | Path, scene_id: str) -> dict[str, np.ndarray]:
    """Scene ``scene_id``'s cache arrays, decoding its frames and writing the cache on first use."""
    scene = Path(root) / scene_id
    if not (scene / TRANSFORMS).is_file():
        raise ValueError(f"dataset scene {scene} listed in {Path(root) / 'dataset.json'} is missing")
    path = cache_path(root, scene_id)
    if not path.is_file():
        path.parent.mkdir(exist_ok=True)
        write_npz(path, decode_scene(scene))
    with np.load(path) as z:
        return {k: z[k] for k in CACHE_DTYPES}
