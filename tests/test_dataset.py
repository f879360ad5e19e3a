"""Dataset generation: the standard layout, its cameras, splits, resume, determinism, readers."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from mi_pipeline.dataset.generate import DatasetConfig, generate_dataset, scene_id, scene_seed, split_of
from mi_pipeline.dataset.layout import FRAME_FILES, TRANSFORMS

RES, VIEWS, SPP, ATLAS = (32, 24), 2, 2, 512


def config(out, **kw) -> DatasetConfig:
    base = {"scenes": 2, "views_per_scene": VIEWS, "res": RES, "seed": 0, "spp": SPP, "atlas_size": ATLAS,
            "progress": False, "workers": 1}
    return DatasetConfig(out, **{**base, **kw})


@pytest.fixture(scope="module")
def dataset(tmp_path_factory, mi):
    root = tmp_path_factory.mktemp("ds")
    return root, generate_dataset(config(root))


@pytest.fixture(scope="module")
def sequence(tmp_path_factory, mi):
    root = tmp_path_factory.mktemp("seq")
    # 16 spp: the mean of a 2-spp frame of a room with a glossy floor strays by up to a tenth.
    generate_dataset(config(root, scenes=1, sequence=6, res=(48, 36), spp=16))
    return root / scene_id(0)


def files(root) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def gl_unproject(doc: dict, frame: dict, depth: np.ndarray) -> np.ndarray:
    """(H, W, 3) world points of every pixel centre from transforms.json alone (OpenGL camera axes)."""
    h, w = depth.shape
    k = {**doc, **frame}  # a frame's own intrinsics win over the shared ones
    u, v = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    p = np.stack([(u - k["cx"]) / k["fl_x"] * depth, -(v - k["cy"]) / k["fl_y"] * depth, -depth], -1)
    m = np.asarray(frame["transform_matrix"])
    return p @ m[:3, :3].T + m[:3, 3]


def gl_project(doc: dict, frame: dict, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pixel (u, v) and camera z (> 0 in front) of world points in a frame, from transforms.json alone."""
    k = {**doc, **frame}
    m = np.linalg.inv(np.asarray(frame["transform_matrix"]))
    p = points @ m[:3, :3].T + m[:3, 3]
    z = -p[..., 2]
    return k["cx"] + k["fl_x"] * p[..., 0] / z, k["cy"] - k["fl_y"] * p[..., 1] / z, z


def test_layout_is_complete_and_consistent(dataset):
    from mi_pipeline.io.images import read_exr, read_png

    root, index = dataset
    w, h = RES
    for s in index["scenes"]:
        folder = root / s["id"]
        for name in ("scene.glb", "scene.xml", "mesh.ply", "parts.json", "lighting.json", "textures/basecolor.png"):
            assert (folder / name).is_file(), name
        doc = json.loads((folder / TRANSFORMS).read_text())
        assert (doc["w"], doc["h"], doc["cx"], doc["cy"]) == (w, h, w / 2, h / 2) and len(doc["frames"]) == VIEWS
        parts = {p["id"] for p in json.loads((folder / "parts.json").read_text())["parts"]}
        for frame in doc["frames"]:
            for key in FRAME_FILES:
                assert (folder / frame[key]).is_file(), frame[key]
            mask = read_png(folder / frame["mask_file_path"], as_float=False) > 0
            depth = read_exr(folder / frame["depth_file_path"])
            normal = read_exr(folder / frame["normal_file_path"])
            part = read_png(folder / frame["part_file_path"], as_float=False)
            rough = read_png(folder / frame["roughness_file_path"])
            assert depth.shape == (h, w) and depth.dtype == np.float32 and mask.mean() > 0.6
            assert np.all(depth[mask] > 0) and np.all(depth[~mask] == 0) and np.all(part[~mask] == 0)
            assert set(np.unique(part[mask])) <= parts and np.all(rough[~mask] == 0)
            assert np.allclose(np.linalg.norm(normal[mask], axis=-1), 1.0, atol=2e-3)
            # World normals face the camera: against the viewing direction (OpenGL -z is forward).
            forward = -np.asarray(frame["transform_matrix"])[:3, 2]
            assert np.mean(normal[mask] @ forward < 0.05) > 0.95
            assert read_png(folder / frame["file_path"]).std() > 0.02
            assert np.all(np.isfinite(read_exr(folder / frame["hdr_file_path"])))


def test_index_card_and_splits(dataset):
    root, index = dataset
    assert json.loads((root / "dataset.json").read_text()) == index
    assert index["version"] == 3 and index["res"] == list(RES) and index["mode"] == "random"
    assert [(s["id"], s["split"], s["frames"]) for s in index["scenes"]] == [
        (scene_id(i), split_of(i), VIEWS) for i in range(2)]
    card = (root / "README.md").read_text()
    assert "mi-pipeline dataset --out" in card and "--views-per-scene 2" in card and "Licence" in card
    splits = [split_of(i) for i in range(2000)]
    for name, frac in (("train", 0.8), ("val", 0.1), ("test", 0.1)):
        assert abs(splits.count(name) / 2000 - frac) < 0.03


def test_depth_reprojects_into_the_neighbour(sequence):
    """Each frame's depth, unprojected with its stored camera and projected into the next frame,
    lands on that frame's depth where the surface is visible in both (closed form, files only)."""
    from mi_pipeline.io.images import read_exr

    doc = json.loads((sequence / TRANSFORMS).read_text())
    frames = doc["frames"]
    assert len(frames) == 6
    for a, b in zip(frames, frames[1:]):
        da, db = read_exr(sequence / a["depth_file_path"]), read_exr(sequence / b["depth_file_path"])
        pts = gl_unproject(doc, a, da)[da > 0]
        u, v, z = gl_project(doc, b, pts)
        inside = (u >= 0) & (u < doc["w"]) & (v >= 0) & (v < doc["h"]) & (z > 0)
        seen = db[v[inside].astype(int), u[inside].astype(int)]
        rel = np.abs(seen - z[inside]) / z[inside]
        assert inside.mean() > 0.5  # six frames of a whole sweep: large steps
        # Nearest-pixel lookup: most points agree to a fraction of a pixel's depth change.
        assert np.median(rel) < 0.02 and np.mean(rel < 0.05) > 0.8


def test_transforms_cameras_render_each_frames_depth(dataset, tmp_path):
    """Random views draw their own field of view: a scene's frames, given to `views` in a
    transforms.json as the cameras of its scene.glb, render each frame's stored depth again; and
    the dataset's reader and the glb's camera nodes give the same cameras."""
    from mi_pipeline.configs import ViewsConfig
    from mi_pipeline.dataset.layout import read_transforms
    from mi_pipeline.io.images import read_exr
    from mi_pipeline.render.views_stage import run_views
    from mi_pipeline.scene.file_cameras import gltf_cameras

    root, index = dataset
    folder = root / index["scenes"][0]["id"]
    doc = json.loads((folder / TRANSFORMS).read_text())
    assert len({f["fl_x"] for f in doc["frames"]}) == VIEWS and "fl_x" not in doc
    # Five views or more are taken as given (fewer start the 5-view schedule): each frame three times.
    frames = [{**f, "file_path": f"{k}{f['name']}.png"} for k in "abc" for f in doc["frames"]]
    given = tmp_path / "transforms.json"
    given.write_text(json.dumps({**doc, "frames": frames}))
    run = run_views(str(folder / "scene.glb"), tmp_path / "run", ViewsConfig(cameras=given), progress=False)
    for frame in frames:
        stored = read_exr(folder / frame["depth_file_path"])
        again = read_exr(run.view_dir(Path(frame["file_path"]).stem) / "depth.exr")
        assert np.array_equal(stored > 0, again > 0)
        np.testing.assert_allclose(again, stored, rtol=1e-5, atol=1e-6)
    for a, b in zip(read_transforms(folder)[1], gltf_cameras(folder / "scene.glb"), strict=True):
        np.testing.assert_allclose(a.to_world, b.to_world, atol=1e-6)
        assert a.fov_x_deg == pytest.approx(b.fov_x_deg, abs=0.05)  # glTF keeps yfov and the aspect ratio


def test_glb_textures_reproduce_the_basecolor_buffer(sequence):
    """scene.glb's mesh and basecolor texture, looked up from a frame's stored camera, give that
    frame's basecolor buffer."""
    import trimesh

    from mi_pipeline.camera import from_nerfstudio
    from mi_pipeline.io.images import read_png, srgb_to_linear
    from mi_pipeline.render import mitsuba_scene
    from mi_pipeline.render.groundtruth import MaterialAtlas, gt_sampler, view_gt
    from mi_pipeline.scene.mesh import Scene

    doc = json.loads((sequence / TRANSFORMS).read_text())
    mesh = trimesh.load(sequence / "scene.glb", force="mesh")
    tex = np.asarray(mesh.visual.material.baseColorTexture.convert("RGB"), np.float32) / 255.0
    # trimesh flips glTF's v (0 = top row) to OpenGL's (0 = bottom row).
    uv = np.asarray(mesh.visual.uv, np.float32) * [1, -1] + [0, 1]
    scene = Scene(mesh.vertices, mesh.faces, np.zeros(len(mesh.faces), np.int32), ["all"], ["object"], uv=uv)
    s = tex.shape[0]
    lookup = gt_sampler(mitsuba_scene.scene(scene),
                        MaterialAtlas(srgb_to_linear(tex), np.zeros((s, s), np.float32), np.zeros((s, s), np.float32)))
    frame = doc["frames"][2]
    cam = from_nerfstudio({**{k: doc[k] for k in ("fl_x", "fl_y", "cx", "cy", "w", "h")}, **frame})
    ours = view_gt(lookup, cam)["basecolor"]
    stored = srgb_to_linear(read_png(sequence / frame["basecolor_file_path"]))
    mask = read_png(sequence / frame["mask_file_path"], as_float=False) > 0
    err = np.abs(ours - stored)[mask]
    assert np.median(err) < 0.01 and np.mean(err < 0.03) > 0.95


def test_scene_xml_renders_the_frames(sequence, mi):
    """scene.xml (mesh, GT textures, the recorded lights) renders frame 0's radiance."""
    from mi_pipeline.io.images import read_exr

    doc = json.loads((sequence / TRANSFORMS).read_text())
    img = np.asarray(mi.render(mi.load_file(str(sequence / "scene.xml")), spp=64), np.float32)[..., :3]
    hdr = read_exr(sequence / doc["frames"][0]["hdr_file_path"])
    assert img.shape == hdr.shape
    assert abs(img.mean() / hdr.mean() - 1.0) < 0.1


def test_schedules(tmp_path, mi):
    from mi_pipeline.dataset.layout import read_transforms

    generate_dataset(config(tmp_path, scenes=1, schedule="paper"))
    _, cams = read_transforms(tmp_path / scene_id(0))
    assert [c.name for c in cams] == ["00", "01", "02", "03", "04"]
    # Views 01-04 orbit the point view 00 looks at: all five look at one point.
    target = cams[0].origin + cams[0].forward * np.linalg.norm(cams[1].origin - cams[0].origin) / (2 * np.sin(np.radians(12.5)))
    for c in cams[1:]:
        to_t = target - c.origin
        assert np.degrees(np.arccos(np.clip(c.forward @ to_t / np.linalg.norm(to_t), -1, 1))) < 10.0


def test_closed_rooms(tmp_path, mi):
    """A closed room has a front wall and a ceiling, is a room to FreeSpace, is lit from inside
    with an exposure from its first view, and every camera stands in its free space; closed = 0
    draws the open rooms of before."""
    from mi_pipeline.dataset.layout import read_transforms
    from mi_pipeline.dataset.rooms import random_room
    from mi_pipeline.render.freespace import FreeSpace

    room, open_room = random_room(3, closed=1.0), random_room(3, closed=0.0)
    assert room.lighting == "interior" and room.exposure is None and set(room.emitters) >= {"ceiling", "lamp_0"}
    assert room.scene.part_names[-1] == "ceiling" and room.scene.part_categories[-1] == "ceiling"
    space = FreeSpace(room.scene)
    assert space.is_room and space.free(room.scene.first_view.origin[None])[0]
    assert open_room.lighting in ("room", "envmap") and "ceiling" not in open_room.scene.part_names
    assert not FreeSpace(open_room.scene).is_walled
    generate_dataset(config(tmp_path, scenes=1, closed=1.0, views_per_scene=3))
    light = json.loads((tmp_path / scene_id(0) / "lighting.json").read_text())
    assert light["preset"] == "interior" and 0 < light["exposure"] < 100
    _, cams = read_transforms(tmp_path / scene_id(0))
    shut = FreeSpace(random_room(scene_seed(0, 0), 1.0).scene)
    assert shut.free(np.stack([c.origin for c in cams])).all()


def test_styled_rooms(tmp_path, mi):
    """A styled room gives each part a material suited to its category (or the coherent style's
    default), so no fabric or wall turns metal; styled = 0 draws the rooms of before, whose
    parts do leave their categories (fabrics and walls turn metal at times)."""
    from mi_pipeline.dataset.rooms import random_room
    from mi_pipeline.materials import LIBRARY
    from mi_pipeline.materials.vocab import DEFAULTS, SUITED

    metals, off_category, unstyled = 0, 0, 0
    for seed in range(12):
        styled, plain = random_room(seed, styled=1.0), random_room(seed, styled=0.0)
        assert styled.styled and not plain.styled and styled.kind == plain.kind
        for name, cat in zip(styled.scene.part_names, styled.scene.part_categories):
            allowed = {*SUITED.get(cat, ()), *DEFAULTS.get(cat, ())}
            assert not allowed or styled.assignments[name].material in allowed, (name, cat)
            off_category += bool(allowed) and plain.assignments[name].material not in allowed
            metals += cat in ("soft", "wall") and LIBRARY[plain.assignments[name].material].metallic >= 0.5
        # The style is drawn from a stream of its own: a room left unstyled by styled = 0.5 is the
        # styled = 0 room, materials and lights alike.
        half = random_room(seed, styled=0.5)
        if not half.styled:
            unstyled += 1
            assert half.assignments == plain.assignments and half.emitters == plain.emitters
    assert off_category > 0 and metals > 0 and unstyled > 0
    # The index and the dataset card count the styled rooms.
    generate_dataset(config(tmp_path, scenes=1, styled=1.0, views_per_scene=1))
    assert json.loads((tmp_path / "dataset.json").read_text())["scenes"][0]["styled"] is True
    assert "1 of 1 rooms styled" in (tmp_path / "README.md").read_text()


def test_resume_and_determinism(dataset, tmp_path):
    import shutil

    root, index = dataset
    before = files(root / scene_id(0)), files(root / scene_id(1))
    mtime0 = (root / scene_id(0) / TRANSFORMS).stat().st_mtime_ns
    shutil.rmtree(root / scene_id(1))
    (root / "s0001.tmp").mkdir()  # a crashed write leaves a temporary folder: not a scene
    again = generate_dataset(config(root))
    assert again == index
    assert (root / scene_id(0) / TRANSFORMS).stat().st_mtime_ns == mtime0
    assert (files(root / scene_id(0)), files(root / scene_id(1))) == before
    other = generate_dataset(config(tmp_path, scenes=1, seed=1))
    assert len(other["scenes"]) == 1
    assert files(tmp_path / scene_id(0)) != before[0]


def test_pool_gives_the_same_bytes(dataset, tmp_path):
    # Two spawned workers, each on one thread of every library, write what this process wrote on all cores.
    root, index = dataset
    assert generate_dataset(config(tmp_path, workers=2)) == index
    for i in range(2):
        assert files(tmp_path / scene_id(i)) == files(root / scene_id(i))


def test_ray_gives_the_same_bytes(dataset, tmp_path):
    # Ray's own scheduling (a local cluster started for the call) renders the same scenes.
    pytest.importorskip("ray")
    root, index = dataset
    assert generate_dataset(config(tmp_path, ray="local")) == index
    for i in range(2):
        assert files(tmp_path / scene_id(i)) == files(root / scene_id(i))


def test_torch_datasets_read_it(dataset):
    from mi_pipeline.dataset.cache import cache_path, decode_scene
    from mi_pipeline.dataset.torch_dataset import MultiViewDataset, SVBRDFDataset

    root, _ = dataset
    ds = SVBRDFDataset(root, split=None, arch="unet-rgb", crop=16, augment=True)
    assert len(ds) == 2 * VIEWS
    item = ds[1]
    assert item["input"].shape == (7, 16, 16) and item["target"].shape == (5, 16, 16)
    assert item["mask"].shape == (1, 16, 16)
    # The cache holds what decoding the files gives; it is reused, not rebuilt.
    path = cache_path(root, scene_id(0))
    mtime = path.stat().st_mtime_ns
    with np.load(path) as z:
        for k, v in decode_scene(root / scene_id(0)).items():
            assert np.array_equal(z[k], v), k
    SVBRDFDataset(root, split=None).raw(0)
    assert path.stat().st_mtime_ns == mtime
    mv = MultiViewDataset(root, split=None, k=2)
    assert len(mv) == 2
    g = mv[0]
    assert g["input"].shape == (2, 7) + RES[::-1] and g["to_world"].shape == (2, 4, 4)
    assert g["depth"].shape == (2,) + RES[::-1] and g["intrinsics"].shape == (2, 3, 3)


def test_webdataset_shards(dataset, tmp_path):
    import shutil

    import webdataset as wds

    from mi_pipeline.dataset.webdataset import write_webdataset

    root, index = dataset
    copy = tmp_path / "copy"
    shutil.copytree(root, copy, ignore=shutil.ignore_patterns(".cache"))
    tars = write_webdataset(copy, per_shard=3)
    samples = list(wds.WebDataset([str(t) for t in tars], shardshuffle=False))
    assert len(samples) == sum(s["frames"] for s in index["scenes"])
    first = samples[0]
    meta = json.loads(first["json"])
    frame = json.loads((copy / meta["scene_id"] / TRANSFORMS).read_text())["frames"][0]
    assert first["__key__"] == f"{meta['scene_id']}_{frame['name']}"
    assert first["rgb.png"] == (copy / meta["scene_id"] / frame["file_path"]).read_bytes()
    assert meta["camera"]["transform_matrix"] == frame["transform_matrix"]
    assert [t.read_bytes() for t in tars] == [t.read_bytes() for t in write_webdataset(copy, per_shard=3)]


def test_gt_matches_materials(dataset):
    """A view's GT roughness / metallic equal the room's materials at its surface points, filtered
    like the GT: 4 x 4 points per pixel through the film's Gaussian, over the covered ones."""
    from mi_pipeline.dataset.layout import read_frame, read_transforms
    from mi_pipeline.dataset.rooms import random_room
    from mi_pipeline.render import mitsuba_scene
    from mi_pipeline.render.film import gaussian_film
    from mi_pipeline.render.gbuffers import render_gbuffers
    from mi_pipeline.render.groundtruth import GT_SUPERSAMPLE as S
    from mi_pipeline.scene.unwrap import unwrap

    root, _ = dataset
    doc, cams = read_transforms(root / scene_id(0))
    f = read_frame(root / scene_id(0), doc["frames"][0], cams[0])
    room = random_room(scene_seed(0, 0), config(root).closed)
    scene, _ = unwrap(room.scene)
    geometry = mitsuba_scene.scene(scene)
    cam = cams[0]
    assert np.array_equal(render_gbuffers(geometry, scene, cam).mask, f.mask)
    gb = render_gbuffers(geometry, scene, cam.with_size(S * cam.width, S * cam.height))
    fns = room.materials()
    rough = np.zeros(gb.depth.shape, np.float32)
    metal = np.zeros(gb.depth.shape, np.float32)
    for pid in np.unique(gb.part[gb.mask]):
        sel = gb.part == pid
        _, r, m = fns[int(pid)](gb.position[sel], gb.normal[sel])
        rough[sel], metal[sel] = r, m
    hits = gaussian_film(gb.mask.astype(np.float32), S)
    m = f.mask
    rough, metal = gaussian_film(rough, S)[m] / hits[m], gaussian_film(metal, S)[m] / hits[m]
    err_r = np.abs(f.roughness[m] - rough)
    err_m = np.abs(f.metallic[m] - metal)
    assert np.median(err_r) < 0.02 and np.mean(err_r < 0.1) > 0.9
    assert np.mean(err_m < 0.02) > 0.95


def test_bad_arguments(tmp_path):
    for kwargs in ({"scenes": 0}, {"views_per_scene": 0}, {"res": (0, 8)}, {"scenes": "2"}, {"sequence": 1},
                   {"schedule": "spiral"}, {"closed": 1.5}, {"workers": -1}):
        with pytest.raises(ValueError, match="dataset: "):
            config(tmp_path, **kwargs)
    assert not any(tmp_path.iterdir())


def test_ray_missing(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now fails as if not installed
    with pytest.raises(ImportError, match=r"pip install 'mi_pipeline\[ray\]'"):
        generate_dataset(config(tmp_path, scenes=1, ray="auto"))
    assert not any(tmp_path.iterdir())


def test_diagnose_the_oracle(dataset, monkeypatch):
    """bench/diagnose.py on the oracle: every covered pixel falls in one material class, one part
    category and one lighting group, nothing is confused for metal or not, the GT mean roughness is
    the predicted one, and there is no colour cast (predicted / GT mean exactly 1 per channel).
    The oracle's basecolor tinted by (1.2, 1, 0.8): the cast is that tint (red / blue 1.5), which
    the scale-invariant basecolor PSNR does not see."""
    from pathlib import Path

    from mi_pipeline.dataset.torch_dataset import SVBRDFDataset

    monkeypatch.syspath_prepend(str(Path(__file__).parents[1] / "bench"))
    import diagnose

    root, index = dataset
    split = index["scenes"][0]["split"]
    ds = SVBRDFDataset(root, split=split)
    covered = sum(int(ds.view(i).mask.sum()) for i in range(len(ds)))
    groups, confusion, _, _, casts = diagnose.diagnose(root, split, "oracle", None)
    for g in groups.values():
        rows = g.rows()
        assert sum(r[1] for r in rows) == covered
        for _, _, _, _, _, gt_r, pred_r, _ in rows:
            assert pred_r == pytest.approx(gt_r, abs=1e-6)
    assert confusion[0, 1] == confusion[1, 0] == 0 and confusion.sum() == covered
    assert casts and all(np.allclose(np.mean(c, axis=0), 1.0, atol=1e-6) for c in casts.values())

    tint = np.array([1.2, 1.0, 0.8], np.float32)
    oracle = diagnose.get_predictor("oracle")

    class Tinted:
        def predict(self, view):
            return {**oracle.predict(view), "basecolor": oracle.predict(view)["basecolor"] * tint}

    monkeypatch.setattr(diagnose, "get_predictor", lambda name, weights=None: Tinted())
    groups, _, _, _, casts = diagnose.diagnose(root, split, "tinted", None)
    for c in casts.values():
        np.testing.assert_allclose(np.mean(c, axis=0), tint, rtol=1e-5)
        assert np.mean([x[0] / x[2] for x in c]) == pytest.approx(1.5, rel=1e-5)
    assert min(r[2] for t in groups.values() for r in t.rows()) > 50  # basecolor dB, scale-invariant


def test_another_layout_version_is_refused(tmp_path):
    """A folder of an older layout (version 2: one focal length for all frames) is neither read
    nor written into, in one line each."""
    from mi_pipeline.dataset.torch_dataset import SVBRDFDataset

    (tmp_path / "dataset.json").write_text(json.dumps({"version": 2, "scenes": []}))
    with pytest.raises(ValueError, match="a version-2 dataset; this mi_pipeline reads and writes version 3"):
        SVBRDFDataset(tmp_path)
    with pytest.raises(ValueError, match="a version-2 dataset"):
        generate_dataset(config(tmp_path, scenes=1))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dataset.json"]
