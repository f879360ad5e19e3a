"""Dataset generation: shard format, splits, resumability, determinism, GT agreement."""

from __future__ import annotations

import json
import sys
import zipfile

import numpy as np
import pytest

from mi_pipeline.dataset import shards
from mi_pipeline.dataset.generate import generate_dataset, scene_seed

RES, VIEWS, SPP = 32, 2, 4


@pytest.fixture(scope="module")
def dataset(tmp_path_factory, mi):
    root = tmp_path_factory.mktemp("ds")
    manifest = generate_dataset(root, scenes=2, views_per_scene=VIEWS, res=RES, seed=0, spp=SPP, progress=False)
    return root, manifest


def _load(path):
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def test_shard_contents(dataset):
    root, _ = dataset
    a = _load(root / "shard_0000.npz")
    shapes = {"rgb": (VIEWS, RES, RES, 3), "basecolor": (VIEWS, RES, RES, 3), "roughness": (VIEWS, RES, RES),
              "metallic": (VIEWS, RES, RES), "depth": (VIEWS, RES, RES), "normal": (VIEWS, RES, RES, 3),
              "mask": (VIEWS, RES, RES), "hdr": (VIEWS, RES, RES, 3)}
    for k, shape in shapes.items():
        assert a[k].shape == shape and a[k].dtype == shards.SHARD_DTYPES[k], k
    m = a["mask"]
    assert m.mean() > 0.6
    assert np.all(a["depth"][m] > 0) and np.all(a["depth"][~m] == 0)
    n = a["normal"][m].astype(np.float32)
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-2)
    # Camera space: visible surfaces face the camera (n_z < 0 along +z forward).
    assert np.mean(n[:, 2] < 0.05) > 0.95
    assert a["rgb"].std() > 5 and np.all(np.isfinite(a["hdr"].astype(np.float32)))
    assert np.all(a["basecolor"][~m] == 0) and np.all(a["roughness"][~m] == 0)


def test_manifest_and_splits(dataset):
    root, manifest = dataset
    assert json.loads((root / "manifest.json").read_text()) == manifest
    assert manifest["version"] == 1 and manifest["res"] == RES
    assert [(s["shard"], s["index"], s["scene"]) for s in manifest["samples"]] == [
        (shards.shard_name(i), k, shards.scene_name(i)) for i in range(2) for k in range(VIEWS)]
    assert all(s["split"] == shards.split_of(int(s["scene"][1:])) for s in manifest["samples"])
    splits = [shards.split_of(i) for i in range(2000)]
    for name, frac in (("train", 0.8), ("val", 0.1), ("test", 0.1)):
        assert abs(splits.count(name) / 2000 - frac) < 0.03


def test_resume_and_determinism(dataset, tmp_path):
    root, manifest = dataset
    before = {p.name: p.read_bytes() for p in root.glob("shard_*.npz")}
    mtime0 = (root / "shard_0000.npz").stat().st_mtime_ns
    (root / "shard_0001.npz").unlink()
    again = generate_dataset(root, scenes=2, views_per_scene=VIEWS, res=RES, seed=0, spp=SPP, progress=False)
    assert again == manifest
    assert (root / "shard_0000.npz").stat().st_mtime_ns == mtime0
    assert {p.name: p.read_bytes() for p in root.glob("shard_*.npz")} == before
    with zipfile.ZipFile(root / "shard_0001.npz") as z:
        assert all(i.date_time == (1980, 1, 1, 0, 0, 0) for i in z.infolist())
    other = generate_dataset(tmp_path, scenes=1, views_per_scene=VIEWS, res=RES, seed=1, spp=SPP, progress=False)
    assert len(other["samples"]) == VIEWS
    assert (tmp_path / "shard_0000.npz").read_bytes() != before["shard_0000.npz"]


def test_ray_gives_the_same_bytes(dataset, tmp_path):
    # Ray's own scheduling (a local cluster started for the call) renders the same shards.
    pytest.importorskip("ray")
    root, manifest = dataset
    again = generate_dataset(tmp_path, scenes=2, views_per_scene=VIEWS, res=RES, seed=0, spp=SPP, progress=False,
                             ray="local")
    assert again == manifest
    for i in range(2):
        name = shards.shard_name(i)
        assert (tmp_path / name).read_bytes() == (root / name).read_bytes(), name


def test_torch_dataset_reads_it(dataset):
    from mi_pipeline.dataset.torch_dataset import SVBRDFDataset

    root, _ = dataset
    ds = SVBRDFDataset(root, split=None, arch="unet-rgb", crop=16, augment=True)
    assert len(ds) == 2 * VIEWS
    item = ds[1]
    assert item["input"].shape[1:] == (16, 16) and item["target"].shape == (5, 16, 16)
    assert item["mask"].shape == (1, 16, 16)


def test_gt_matches_materials(dataset):
    """A view's GT roughness / metallic equal the room's materials at its surface points, filtered
    like the GT: 4 x 4 points per pixel through the film's Gaussian, over the covered ones."""
    from mi_pipeline.dataset.rooms import random_cameras, random_room
    from mi_pipeline.render import mitsuba_scene
    from mi_pipeline.render.film import gaussian_film
    from mi_pipeline.render.gbuffers import render_gbuffers
    from mi_pipeline.render.groundtruth import GT_SUPERSAMPLE as S
    from mi_pipeline.scene.unwrap import unwrap

    root, _ = dataset
    a = _load(root / "shard_0000.npz")
    seed = scene_seed(0, 0)
    room = random_room(seed)
    scene, _ = unwrap(room.scene)
    geometry = mitsuba_scene.scene(scene)
    cam = random_cameras(geometry, scene, VIEWS, RES, RES, seed)[0]
    assert np.array_equal(render_gbuffers(geometry, scene, cam).mask, a["mask"][0])
    gb = render_gbuffers(geometry, scene, cam.with_size(S * RES, S * RES))
    fns = room.materials()
    rough = np.zeros(gb.depth.shape, np.float32)
    metal = np.zeros(gb.depth.shape, np.float32)
    for pid in np.unique(gb.part[gb.mask]):
        sel = gb.part == pid
        _, r, m = fns[int(pid)](gb.position[sel], gb.normal[sel])
        rough[sel], metal[sel] = r, m
    hits = gaussian_film(gb.mask.astype(np.float32), S)
    m = a["mask"][0]
    rough, metal = gaussian_film(rough, S)[m] / hits[m], gaussian_film(metal, S)[m] / hits[m]
    err_r = np.abs(a["roughness"][0][m] / 255.0 - rough)
    err_m = np.abs(a["metallic"][0][m] / 255.0 - metal)
    assert np.median(err_r) < 0.02 and np.mean(err_r < 0.1) > 0.9
    assert np.mean(err_m < 0.02) > 0.95


def test_bad_arguments(tmp_path):
    for kwargs in ({"scenes": 0, "views_per_scene": 1}, {"scenes": 1, "views_per_scene": 0},
                   {"scenes": 1, "views_per_scene": 1, "res": 0}, {"scenes": "2", "views_per_scene": 1}):
        with pytest.raises(ValueError, match="dataset: "):
            generate_dataset(tmp_path, **kwargs)


def test_ray_missing(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now fails as if not installed
    with pytest.raises(ImportError, match=r"pip install 'mi_pipeline\[ray\]'"):
        generate_dataset(tmp_path, scenes=1, views_per_scene=1, ray="auto")
    assert not any(tmp_path.iterdir())
