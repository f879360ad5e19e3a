"""WebDataset tar shards of a dataset in the standard layout, for streaming at scale.

``ROOT/webdataset/<split>-NNNNNN.tar``: one sample per frame, keyed ``<scene_id>_<frame>``,
whose members are the frame's files as stored in the layout (``rgb.png``, ``hdr.exr``,
``depth.exr``, ``normal.exr``, ``basecolor.png``, ``roughness.png``, ``metallic.png``,
``part.png``, ``mask.png``) and ``json``: the frame's nerfstudio camera (``transform_matrix``,
``fl_x fl_y cx cy w h``), its scene id and split. Shards hold ``per_shard`` samples, scenes
in index order; member timestamps are fixed, so the same dataset gives the same bytes.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from mi_pipeline.dataset.layout import FRAME_FILES, INTRINSICS, read_transforms

# transforms.json frame key -> member extension in a sample.
MEMBERS = {key: f"{'rgb' if key == 'file_path' else key.removesuffix('_file_path')}{suffix}"
           for key, (_, suffix) in FRAME_FILES.items()}


def write_webdataset(root: str | Path, per_shard: int = 1000) -> list[Path]:
    """Write ROOT/webdataset/ from ROOT/dataset.json's scenes (replacing it); returns the shard paths."""
    import webdataset as wds

    from mi_pipeline.dataset.generate import read_index

    root = Path(root)
    index = read_index(root)
    out = root / "webdataset"
    tmp = root / "webdataset.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    for split in ("train", "val", "test"):
        scenes = [s["id"] for s in index["scenes"] if s["split"] == split]
        if not scenes:
            continue
        with wds.ShardWriter(str(tmp / f"{split}-%06d.tar"), maxcount=per_shard, verbose=0, mtime=0.0) as sink:
            for sid in scenes:
                doc, _ = read_transforms(root / sid)
                for frame in doc["frames"]:
                    sample = {"__key__": f"{sid}_{frame['name']}"}
                    for key, member in MEMBERS.items():
                        sample[member] = (root / sid / frame[key]).read_bytes()
                    camera = {k: frame.get(k, doc.get(k)) for k in (*INTRINSICS, "transform_matrix")}
                    sample["json"] = json.dumps({"scene_id": sid, "split": split, "frame": frame["name"],
                                                 "camera": camera}).encode()
                    sink.write(sample)
    shutil.rmtree(out, ignore_errors=True)
    tmp.rename(out)
    return sorted(out.glob("*.tar"))
