"""Contracts every registered predictor and generator keeps (parametrised over the registries)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from mi_pipeline.registry import GENERATORS, PREDICTORS, Registry

H, W = 37, 29  # odd on purpose: networks pad to their size multiple and crop back


def odd_view(seed: int = 0):
    from mi_pipeline.svbrdf.predictors import ViewInput

    rng = np.random.default_rng(seed)
    rgb = rng.random((H, W, 3), dtype=np.float32)
    depth = rng.uniform(1.0, 4.0, (H, W)).astype(np.float32)
    n = rng.normal(size=(H, W, 3)).astype(np.float32)
    mask = np.ones((H, W), bool)
    mask[:5, :7] = False
    depth[~mask] = 0.0
    gt = {"basecolor": rgb, "roughness": depth / 4.0, "metallic": mask.astype(np.float32)}
    feats = [torch.randn(1, 8, 8, 8).numpy(), torch.randn(1, 8, 16, 16).numpy()]
    return ViewInput(rgb, depth, n / np.linalg.norm(n, axis=-1, keepdims=True), mask, gt, feats, "odd")


def weights_for(name: str, folder: Path) -> Path | None:
    """Random weights in the predictor's own format, or None when it needs none."""
    from mi_pipeline.svbrdf.hyperfeatures import UNetHF
    from mi_pipeline.svbrdf.modelio import build_model, save_model

    entry = PREDICTORS.get(name)
    if entry.weights is None:
        return None
    if not entry.weights.endswith(".safetensors"):
        pytest.skip(f"{name}: no random weights can be made for a {entry.weights!r} folder here (see its own tests)")
    torch.manual_seed(0)
    model = UNetHF([8, 8], "lite") if "hyperfeatures" in entry.inputs else build_model(name)
    save_model(model, folder / entry.weights, name)
    return folder / entry.weights


def options_for(name: str, folder: Path) -> dict:
    """PredictConfig options a predictor needs: the maps predictor reads odd_view's GT from a folder, marigold-iid a tiny model."""
    from mi_pipeline.io.images import write_exr

    if name == "marigold-iid":
        pytest.importorskip("diffusers")
        from tiny_models import save_tiny_marigold

        return {"weights": save_tiny_marigold(folder / "marigold")}
    if name != "maps":
        return {}
    for k, v in odd_view().gt.items():
        (folder / "maps" / "odd").mkdir(parents=True, exist_ok=True)
        write_exr(folder / "maps" / "odd" / f"{k}.exr", v)
    return {"maps": folder / "maps"}


@pytest.mark.parametrize("name", PREDICTORS.names())
def test_predictor_contract(name, tmp_path):
    from mi_pipeline.svbrdf.predictors import get_predictor

    options = {"weights": weights_for(name, tmp_path), **options_for(name, tmp_path)}
    view = odd_view()
    a = get_predictor(name, **options).predict(view)
    b = get_predictor(name, **options).predict(view)
    assert set(a) == {"basecolor", "roughness", "metallic"}
    assert a["basecolor"].shape == (H, W, 3) and a["roughness"].shape == (H, W) and a["metallic"].shape == (H, W)
    for k, v in a.items():
        assert v.dtype == np.float32 and np.isfinite(v).all() and v.min() >= 0.0 and v.max() <= 1.0, k
        np.testing.assert_array_equal(v, b[k], err_msg=f"{name} is not deterministic ({k})")


def test_predictor_entries_declare_known_inputs():
    known = {"rgb", "depth", "normals", "gt", "hyperfeatures"}
    for name in PREDICTORS.names():
        assert set(PREDICTORS.get(name).inputs) <= known, name


@pytest.fixture(scope="module")
def tiny_views(mi, tmp_path_factory):
    from mi_pipeline.configs import ViewsConfig
    from mi_pipeline.generate.protocol import ViewConditions
    from mi_pipeline.io.cameras import read_cameras_file
    from mi_pipeline.io.scene_files import read_scene
    from mi_pipeline.io.views import read_gbuffers
    from mi_pipeline.render.views_stage import run_views

    run = run_views("bathroom", tmp_path_factory.mktemp("gen") / "run", ViewsConfig(res=(40, 32)), progress=False)
    cams = read_cameras_file(run.cameras_path)[:2]
    views = [ViewConditions(c, read_gbuffers(run.view_dir(c.name)), i) for i, c in enumerate(cams)]
    return read_scene(run.scene_dir), views


@pytest.mark.parametrize("name", GENERATORS.names())
def test_generator_contract(name, tiny_views, tmp_path):
    from mi_pipeline.configs import GenerateConfig
    from mi_pipeline.generate.progressive import run_progressive
    from mi_pipeline.io.images import linear_to_srgb, srgb_to_linear, write_png
    from mi_pipeline.reproject.warp import reproject

    scene, views = tiny_views
    entry = GENERATORS.get(name)
    image = tmp_path / "v0.png"
    write_png(image, np.random.default_rng(1).random((32, 40, 3), dtype=np.float32))
    cfg = GenerateConfig(generator=name, prompt="oak floor", spp=2, images=(image,) if "images" in entry.inputs else ())
    try:
        gen = entry.cls.from_config(cfg, scene)
    except (FileNotFoundError, ImportError, ValueError) as e:
        pytest.skip(f"{name} cannot be built here: {str(e).splitlines()[0]}")
    out = run_progressive(gen, views)
    for o in out:
        assert o.rgb.shape == (32, 40, 3) and o.rgb.dtype == np.float32 and 0 <= o.rgb.min() and o.rgb.max() <= 1
    # Known pixels of view 1 are view 0 reprojected, whatever the generator painted there.
    warp = reproject(views[1].camera, views[1].gbuffers.depth,
                     [(views[0].camera, srgb_to_linear(out[0].rgb), views[0].gbuffers.depth)], depth_tol=0.02)
    known = out[1].known
    assert known.mean() > 0.2
    np.testing.assert_allclose(out[1].rgb[known], linear_to_srgb(warp.image)[known], atol=1e-6)
    # The same config and seed give the same images.
    again = run_progressive(entry.cls.from_config(cfg, scene), views)
    for o, p in zip(out, again):
        np.testing.assert_array_equal(o.rgb, p.rgb)


def test_entry_point_plugin_is_discovered(monkeypatch):
    """A third-party class with a ``registry_entry`` comes in through the entry-point group."""
    from importlib import metadata

    class Fake:
        """fake: a plugin predictor."""

        registry_entry = {"inputs": ("rgb",)}

    class EP:
        name = "fake-plugin"

        def load(self):
            return Fake

    monkeypatch.setattr(metadata, "entry_points", lambda group: [EP()] if group == "test.group" else [])
    reg = Registry("predictor", "test.group", ())
    assert reg.names() == ("fake-plugin",) and reg.get("fake-plugin").cls is Fake
    assert reg.get("fake-plugin").summary == "fake: a plugin predictor."
    with pytest.raises(ValueError, match=r"unknown predictor 'x' \(have: fake-plugin\)"):
        reg.get("x")
