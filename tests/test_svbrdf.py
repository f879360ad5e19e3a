"""Tests of mi_pipeline.svbrdf (predictors, loss, training) and the torch Dataset."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from mi_pipeline.dataset.torch_dataset import SVBRDFDataset, hue_rotation
from mi_pipeline.io.images import linear_to_srgb
from mi_pipeline.svbrdf.baseline import estimate
from mi_pipeline.svbrdf.hyperfeatures import UNetHF
from mi_pipeline.svbrdf.inputs import make_input, normalize_depth
from mi_pipeline.svbrdf.loss import LPIPS, SVBRDFLoss, linrgb_to_ycxcz, load_lpips, ycxcz_to_linrgb
from mi_pipeline.svbrdf.modelio import build_model, load_model, save_model
from mi_pipeline.registry import PREDICTORS
from mi_pipeline.svbrdf.predictors import ViewInput, get_predictor
from mi_pipeline.svbrdf.train import TrainConfig, train
from mi_pipeline.svbrdf.unet import UNet, count_parameters


def random_view(h: int, w: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """rgb (h, w, 3), depth (h, w), normals (h, w, 3), mask (h, w) with a hole of no surface."""
    rng = np.random.default_rng(seed)
    rgb = rng.random((h, w, 3), dtype=np.float32)
    depth = (1.0 + rng.random((h, w))).astype(np.float32)
    n = rng.normal(size=(h, w, 3)).astype(np.float32)
    n /= np.linalg.norm(n, axis=2, keepdims=True)
    mask = np.ones((h, w), bool)
    mask[: h // 4, : w // 4] = False
    depth[~mask] = 0.0
    return rgb, depth, n, mask


def write_dataset(root: Path, n: int = 16, res: int = 32, per_scene: int = 4) -> Path:
    """A tiny synthetic dataset in the standard layout (frames, transforms.json and parts.json: one
    floor; the last scene is the val split): basecolor = a smooth function of rgb, surfaces facing the camera."""
    from mi_pipeline.camera import look_at
    from mi_pipeline.dataset.generate import INDEX, VERSION
    from mi_pipeline.dataset.layout import TRANSFORMS, Frame, transforms_doc, write_frame
    from mi_pipeline.io.images import srgb_to_linear

    rng = np.random.default_rng(0)
    yy, xx = (np.mgrid[0:res, 0:res] / res).astype(np.float32)
    scenes = []
    for s in range(n // per_scene):
        sid, split = f"s{s:04d}", "val" if s == n // per_scene - 1 else "train"
        folder = root / sid
        folder.mkdir(parents=True)
        entries = []
        for k in range(per_scene):
            cam = look_at([0.3 * k, 1.0, 3.0], [0.0, 1.0, 0.0], fov_x_deg=60.0, width=res, height=res, name=f"{k:02d}")
            base = np.stack([xx, yy, 0.5 * (xx + yy)], -1) * rng.random(3).astype(np.float32)
            rgb = np.clip(base * (0.5 + 0.5 * xx[..., None]), 0, 1)
            normal = np.broadcast_to(-cam.forward.astype(np.float32), (res, res, 3))
            frame = Frame(cam, rgb, rgb, 2.0 + yy, normal, srgb_to_linear(base), np.full((res, res), 0.5, np.float32),
                          np.zeros((res, res), np.float32), np.ones((res, res), np.int32), np.ones((res, res), bool))
            entries.append(write_frame(folder, frame))
        (folder / TRANSFORMS).write_text(json.dumps(transforms_doc(entries, {"split": split})))
        (folder / "parts.json").write_text(json.dumps({"parts": [{"id": 1, "name": "floor", "category": "floor"}]}))
        scenes.append({"id": sid, "split": split, "frames": per_scene})
    (root / INDEX).write_text(json.dumps({"version": VERSION, "res": [res, res], "scenes": scenes}))
    return root


@pytest.fixture
def no_lpips(monkeypatch, tmp_path):
    monkeypatch.setenv("MI_PIPELINE_LPIPS_WEIGHTS", str(tmp_path / "absent.pth"))


class TestUNet:
    def test_shapes_and_range(self):
        torch.manual_seed(0)
        model = UNet(7, "lite").eval()
        with torch.no_grad():
            out = model(torch.randn(2, 7, 64, 96))
        assert out.shape == (2, 5, 64, 96)
        with pytest.raises(ValueError, match="multiple of 32"):
            model(torch.randn(1, 7, 40, 40))

    def test_predictor_pads_odd_sizes(self, tmp_path):
        save_model(build_model("unet-rgb"), tmp_path / "w.safetensors", "unet-rgb")
        pred = get_predictor("unet-rgb", str(tmp_path / "w.safetensors"))
        out = pred.predict(ViewInput(*random_view(37, 51)))
        assert out["basecolor"].shape == (37, 51, 3) and out["roughness"].shape == (37, 51)
        for v in out.values():
            assert v.dtype == np.float32 and np.isfinite(v).all() and v.min() >= 0 and v.max() <= 1

    def test_parameter_counts(self):
        assert 3e6 < count_parameters(UNet(7, "lite")) < 5e6
        assert 90e6 < count_parameters(UNet(7, "ddpm")) < 110e6
        assert 200e6 < count_parameters(UNet(7, "paper")) < 260e6


class TestWeights:
    def test_round_trip(self, tmp_path):
        torch.manual_seed(1)
        model = build_model("unet-rgb-nogeom").eval()
        save_model(model, tmp_path / "w.safetensors", "unet-rgb-nogeom")
        rgb, depth, n, mask = random_view(32, 32)
        pred = get_predictor("unet-rgb-nogeom", str(tmp_path / "w.safetensors"))
        a = pred.predict(ViewInput(rgb, depth, n, mask))
        b = get_predictor("unet-rgb-nogeom", str(tmp_path / "w.safetensors")).predict(ViewInput(rgb, depth, n, mask))
        x = torch.from_numpy(make_input(rgb, None, None, "unet-rgb-nogeom"))[None]
        with torch.no_grad():
            direct = (0.5 * model(x).clamp(-1, 1) + 0.5)[0, 3].numpy()
        for k in a:
            np.testing.assert_array_equal(a[k], b[k])
        np.testing.assert_allclose(a["roughness"], direct, atol=1e-5)

    def test_half_storage(self, tmp_path):
        # float16 files are half the size and load back into the float32 model within fp16 rounding.
        torch.manual_seed(2)
        model = build_model("unet-rgb").eval()
        save_model(model, tmp_path / "f32.safetensors", "unet-rgb")
        save_model(model, tmp_path / "f16.safetensors", "unet-rgb", half=True)
        ratio = (tmp_path / "f16.safetensors").stat().st_size / (tmp_path / "f32.safetensors").stat().st_size
        assert 0.49 < ratio < 0.51
        loaded, _ = load_model(tmp_path / "f16.safetensors", "unet-rgb")
        for (k, a), b in zip(model.state_dict().items(), loaded.state_dict().values()):
            assert b.dtype == a.dtype == torch.float32, k
            torch.testing.assert_close(b, a, rtol=1e-3, atol=1e-7)
            assert torch.equal(b, a.half().float()), k

    def _rewrite(self, src: Path, dst: Path, **meta: str) -> Path:
        from safetensors import safe_open
        from safetensors.torch import load_file, save_file

        with safe_open(str(src), framework="pt") as f:
            m = dict(f.metadata())
        save_file(load_file(str(src)), str(dst), metadata={**m, **meta})
        return dst

    def test_mismatches(self, tmp_path):
        src = tmp_path / "w.safetensors"
        save_model(build_model("unet-rgb"), src, "unet-rgb")
        with pytest.raises(ValueError, match="for arch 'unet-rgb', not 'unet-rgb-nogeom'"):
            get_predictor("unet-rgb-nogeom", str(src))
        bad = self._rewrite(src, tmp_path / "p.safetensors", preset="paper")
        with pytest.raises(ValueError, match="do not match the unet-rgb 'paper' preset") as e:
            get_predictor("unet-rgb", str(bad))
        assert "\n" not in str(e.value)
        bad = self._rewrite(src, tmp_path / "c.safetensors", in_channels="3")
        with pytest.raises(ValueError, match="take 3 input channels, but unet-rgb takes 7"):
            get_predictor("unet-rgb", str(bad))
        bad = self._rewrite(src, tmp_path / "u.safetensors", preset="huge")
        with pytest.raises(ValueError, match="unknown preset 'huge'"):
            get_predictor("unet-rgb", str(bad))

    def test_missing_and_unknown(self, tmp_path):
        with pytest.raises(FileNotFoundError, match="mi-pipeline train"):
            get_predictor("unet-rgb", str(tmp_path / "none.safetensors"))
        with pytest.raises(ValueError, match="unknown predictor 'pix2pix' \\(have: " + ", ".join(PREDICTORS.names())):
            get_predictor("pix2pix")

    def test_oracle_and_baseline(self):
        rgb, depth, n, mask = random_view(16, 16)
        gt = {"basecolor": rgb, "roughness": depth, "metallic": mask.astype(np.float32)}
        out = get_predictor("oracle").predict(ViewInput(rgb, depth, n, mask, gt))
        np.testing.assert_array_equal(out["basecolor"], rgb)
        with pytest.raises(ValueError, match="ground-truth"):
            get_predictor("oracle").predict(ViewInput(rgb, depth, n, mask))
        out = get_predictor("baseline").predict(ViewInput(rgb, depth, n, mask))
        assert out["basecolor"].shape == (16, 16, 3) and out["metallic"].shape == (16, 16)


class TestInputs:
    def test_make_input(self):
        rgb, depth, n, mask = random_view(8, 10)
        assert make_input(rgb, depth, n, "unet-rgb", mask).shape == (7, 8, 10)
        assert make_input(rgb, None, None, "unet-rgb-nogeom").shape == (3, 8, 10)
        x = make_input(rgb, depth, n, "unet-hf", mask)
        assert x.shape == (5, 8, 10) and x[0].min() >= -1 and x[0].max() <= 1
        d = normalize_depth(depth, mask)
        assert d.max() == 1.0 and (d[~mask] == 0).all()
        assert (x[2:][:, ~mask] == 0).all()
        with pytest.raises(ValueError, match="needs depth and normals"):
            make_input(rgb, None, None, "unet-rgb")

    def test_dataset_flip_and_crop(self, tmp_path):
        write_dataset(tmp_path)
        plain = SVBRDFDataset(tmp_path, "train", "unet-rgb")
        assert len(plain) == 12 and len(SVBRDFDataset(tmp_path, "val")) == 4
        s = plain[0]
        assert s["input"].shape == (7, 32, 32) and s["target"].shape == (5, 32, 32)
        assert s["mask"].shape == (1, 32, 32) and s["mask"].dtype == torch.bool
        aug = SVBRDFDataset(tmp_path, "train", "unet-rgb", augment=True, seed=3)
        flipped = 0
        for i in range(12):
            a, p = aug[i], plain[i]
            if not torch.equal(a["input"], p["input"]):
                # Mirrored: the image flips and the normals' x component changes sign.
                flipped += 1
                torch.testing.assert_close(a["input"][:3], p["input"][:3].flip(-1))
                torch.testing.assert_close(a["input"][4], -p["input"][4].flip(-1))
                torch.testing.assert_close(a["target"], p["target"].flip(-1))
        assert 0 < flipped < 12
        crop = SVBRDFDataset(tmp_path, "train", "unet-rgb", crop=16, augment=True)
        assert crop[5]["input"].shape == (7, 16, 16) and crop[5]["target"].shape == (5, 16, 16)

    def test_hue_rotation(self, tmp_path):
        # A rotation about the grey axis: orthonormal, greys fixed, a third of a turn permutes R, G, B.
        rot = hue_rotation(1.234)
        np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-6)
        np.testing.assert_allclose(rot @ np.full(3, 0.4), np.full(3, 0.4), atol=1e-6)
        np.testing.assert_allclose(hue_rotation(2 * np.pi / 3) @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-6)
        write_dataset(tmp_path)
        flips = SVBRDFDataset(tmp_path, "train", "unet-rgb", augment=True, seed=3)
        turned = SVBRDFDataset(tmp_path, "train", "unet-rgb", augment=True, seed=3, hue=1.0)
        angles = []
        for i in range(12):
            a, f = turned[i], flips[i]
            # Geometry, roughness and metallic untouched; image and basecolor turned by one rotation.
            assert torch.equal(a["input"][3:], f["input"][3:]) and torch.equal(a["target"][3:], f["target"][3:])
            src, dst = f["target"][:3].reshape(3, -1).numpy(), a["target"][:3].reshape(3, -1).numpy()
            inside = (dst > 1e-3).all(0) & (dst < 1 - 1e-3).all(0)  # pixels the clip left alone
            rot = np.linalg.lstsq(src[:, inside].T, dst[:, inside].T, rcond=None)[0].T
            # The fitted map is a proper rotation that fixes grey, and the image went through it too
            # (on [-1, 1] inputs it is the same map, since it fixes the grey axis), then clipped.
            np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-4)
            np.testing.assert_allclose(rot @ np.ones(3), np.ones(3), atol=1e-4)
            img = np.clip(np.einsum("ij,jhw->ihw", rot, f["input"][:3].numpy()), -1, 1)
            np.testing.assert_allclose(a["input"][:3].numpy(), img, atol=1e-3)
            angles.append(np.arccos(np.clip((np.trace(rot) - 1) / 2, -1, 1)))
        assert np.ptp(angles) > 0.5  # a fresh angle per sample
        with pytest.raises(ValueError, match="hue must be a probability"):
            SVBRDFDataset(tmp_path, "train", hue=1.5)


class TestLoss:
    def test_flip_color_space(self):
        white = linrgb_to_ycxcz(torch.ones(1, 3, 1, 1)).flatten()
        black = linrgb_to_ycxcz(torch.zeros(1, 3, 1, 1)).flatten()
        torch.testing.assert_close(white, torch.tensor([100.0, 0.0, 0.0]), atol=1e-4, rtol=0)
        torch.testing.assert_close(black, torch.tensor([-16.0, 0.0, 0.0]), atol=1e-4, rtol=0)
        rgb = torch.rand(2, 3, 4, 4, dtype=torch.float64)
        torch.testing.assert_close(ycxcz_to_linrgb(linrgb_to_ycxcz(rgb)), rgb)
        grey = torch.linspace(0, 1, 11).view(1, 1, 11, 1).expand(1, 3, 11, 1)
        assert (linrgb_to_ycxcz(grey)[0, 0].diff(dim=0) > 0).all()
        red = linrgb_to_ycxcz(torch.tensor([1.0, 0, 0]).view(1, 3, 1, 1)).flatten()
        assert red[1] > 0  # red sits on the positive Cx (red-green) axis

    def test_zero_gradients_and_mask(self, no_lpips):
        loss = SVBRDFLoss()
        t = torch.rand(2, 5, 16, 16)
        mask = torch.ones(2, 1, 16, 16, dtype=torch.bool)
        mask[:, :, :8] = False
        total, terms = loss(t.clone(), t, mask)
        assert float(total) == 0.0 and set(terms) == {"basecolor_flip_l1", "metallic_l1", "roughness_l1"}
        p = torch.rand(2, 5, 16, 16, requires_grad=True)
        total, _ = loss(p, t, mask)
        total.backward()
        assert float(total.detach()) > 0 and p.grad[:, :, 8:].abs().sum() > 0
        assert p.grad[:, :, :8].abs().sum() == 0
        q = p.detach().clone()
        q[:, :, :8] = torch.rand(2, 5, 8, 16)
        assert torch.isclose(loss(q, t, mask)[0], loss(p.detach(), t, mask)[0])

    def test_ssim_map_matches_skimage(self):
        from skimage.metrics import structural_similarity

        from mi_pipeline.svbrdf.loss import ssim_map

        rng = np.random.default_rng(3)
        a = rng.random((40, 48)).astype(np.float32)
        b = np.clip(a + rng.normal(0, 0.1, a.shape), 0, 1).astype(np.float32)
        _, ref = structural_similarity(a, b, data_range=1.0, full=True)
        got = ssim_map(torch.from_numpy(a)[None, None], torch.from_numpy(b)[None, None])[0, 0].numpy()
        # skimage crops its border; inside it the maps agree.
        np.testing.assert_allclose(got[3:-3, 3:-3], ref[3:-3, 3:-3], atol=1e-4)
        same = ssim_map(torch.from_numpy(a)[None, None], torch.from_numpy(a)[None, None])
        torch.testing.assert_close(same, torch.ones_like(same))

    def test_roughness_ssim_term(self, no_lpips):
        pred = torch.rand(2, 5, 32, 32, requires_grad=True)
        target, mask = torch.rand(2, 5, 32, 32), torch.ones(2, 1, 32, 32)
        assert SVBRDFLoss().loss_terms()["roughness_ssim"] is None  # the paper's loss by default
        loss = SVBRDFLoss(ssim_r=2.0)
        assert loss.loss_terms()["roughness_ssim"] == pytest.approx(2.0 * 0.5)
        total, terms = loss(pred, target, mask)
        assert 0.5 < terms["roughness_ssim"].item() < 1.5
        total.backward()
        assert pred.grad[:, 3].abs().sum() > 0
        _, exact = loss(target.clone(), target, mask)
        assert exact["roughness_ssim"].item() == pytest.approx(0.0, abs=1e-5)

    def test_edge_and_metal_terms(self, no_lpips):
        # A step edge in the target's roughness, a flat prediction: one horizontal difference
        # of 1 in each row of 7 pairs, none vertically, so the term is (1 / 7) / 2.
        target, pred, mask = torch.zeros(1, 5, 8, 8), torch.zeros(1, 5, 8, 8), torch.ones(1, 1, 8, 8)
        target[:, 3, :, 4:] = 1.0
        loss = SVBRDFLoss(grad_r=1.0)
        assert loss.loss_terms()["roughness_grad_l1"] == 0.5
        assert loss(pred, target, mask)[1]["roughness_grad_l1"].item() == pytest.approx(1 / 14)
        # Pairs with a pixel outside the mask do not count.
        half = mask.clone()
        half[..., 4:] = 0.0
        assert loss(pred, target, half)[1]["roughness_grad_l1"].item() == 0.0
        # Metal pixels weigh 1 + metal_weight: 16 of 64 metal, all predicted 0: 16 * 4 / (48 + 16 * 4).
        target[:, 4, :4, :4] = 1.0
        for w, expected in ((0.0, 16 / 64), (3.0, 64 / 112)):
            assert SVBRDFLoss(metal_weight=w)(pred, target, mask)[1]["metallic_l1"].item() == pytest.approx(expected)
        target[:, 4] = 0.0
        target[:, 4, :2, :2] = 1.0
        # 4 metal pixels weigh 4 each: 16 / (60 + 16).
        assert SVBRDFLoss(metal_weight=3.0)(pred, target, mask)[1]["metallic_l1"].item() == pytest.approx(16 / 76)
        # The squared error: a pixel predicted 0.5 pays 0.25 whatever its class (0.5 under L1).
        half_metal = torch.full_like(pred, 0.5)
        l2 = SVBRDFLoss(metal_loss="l2")
        assert l2.loss_terms()["metallic_l2"] == 2.0 and "metallic_l1" not in l2.loss_terms()
        assert l2(half_metal, target, mask)[1]["metallic_l2"].item() == pytest.approx(0.25)
        assert l2(pred, target, mask)[1]["metallic_l2"].item() == pytest.approx(4 / 64)
        # The per-sample log: sample 0 off by 0.01 everywhere (MSE 1e-4), sample 1 by 0.5 (MSE 0.25).
        two_t, two_m = torch.zeros(2, 5, 8, 8), torch.ones(2, 1, 8, 8)
        two_p = two_t.clone()
        two_p[0, 4], two_p[1, 4] = 0.01, 0.5
        two_p.requires_grad_(True)
        term = SVBRDFLoss(metal_loss="logmse")(two_p, two_t, two_m)[1]["metallic_logmse"]
        expected = (math.log(1e-4 + 1e-4) + math.log(0.25 + 1e-4)) / 2 / 10
        assert term.item() == pytest.approx(expected, rel=1e-5)
        # A sample's weight is 1 / (its MSE + 1e-4): the nearly right one pulls ~1250x harder per unit error.
        term.backward()
        g = two_p.grad[:, 4, 0, 0] / two_p.detach()[:, 4, 0, 0]
        assert (g[0] / g[1]).item() == pytest.approx((0.25 + 1e-4) / 2e-4, rel=1e-4)
        with pytest.raises(ValueError, match="unknown metal loss"):
            SVBRDFLoss(metal_loss="bce")

    def test_lpips_disabled_reported(self, no_lpips):
        loss = SVBRDFLoss()
        assert loss.lpips is None and "LPIPS disabled" in loss.lpips_status
        terms = loss.loss_terms()
        assert terms["basecolor_lpips"] is None and terms["roughness_lpips"] is None
        assert terms["basecolor_flip_l1"] == 1.0 and terms["metallic_l1"] == 2.0 and terms["roughness_l1"] == 0.5

    def test_lpips_from_local_files(self, tmp_path, monkeypatch):
        net = LPIPS("alex")
        torch.save({f"features.{k}": v for k, v in net.features.state_dict().items()}, tmp_path / "alex.pth")
        lin = {f"lin{i}.model.1.weight": torch.rand_like(m.weight) for i, m in enumerate(net.lins)}
        torch.save(lin, tmp_path / "lin.pth")
        monkeypatch.setenv("MI_PIPELINE_LPIPS_WEIGHTS", str(tmp_path / "alex.pth"))
        monkeypatch.setenv("MI_PIPELINE_LPIPS_LIN", str(tmp_path / "lin.pth"))
        model, status = load_lpips()
        assert model is not None and "enabled" in status
        loss = SVBRDFLoss()
        assert loss.loss_terms()["basecolor_lpips"] == 0.5 and loss.loss_terms()["roughness_lpips"] == 0.25
        t = torch.rand(1, 5, 64, 64)
        mask = torch.ones(1, 1, 64, 64)
        assert float(loss(t, t, mask)[0]) == pytest.approx(0.0, abs=1e-6)
        total, terms = loss(torch.rand(1, 5, 64, 64), t, mask)
        assert float(terms["basecolor_lpips"]) > 0 and float(terms["roughness_lpips"]) > 0


class TestTrain:
    def test_train_and_resume(self, tmp_path, no_lpips):
        data = write_dataset(tmp_path / "data")
        cfg = TrainConfig(data=str(data), out=str(tmp_path / "run"), arch="unet-rgb", epochs=5, max_steps=2,
                          batch_size=4, crop=32, lr=1e-3, log_every=1)
        m = train(cfg)
        assert m["steps"] == 2 and np.isfinite(m["final_train_loss"])
        ckpts = sorted((tmp_path / "run/checkpoints").glob("step_*.pt"))
        assert ckpts[-1].name == "step_00000002.pt"
        assert (tmp_path / "run/checkpoints/step_00000002.safetensors").is_file()
        log = (tmp_path / "run/train.log").read_text()
        assert "LPIPS disabled" in log and "psnr_basecolor" in log
        with pytest.raises(ValueError, match="pass --resume"):
            train(cfg)
        m = train(dataclasses.replace(cfg, max_steps=4, resume=True))
        assert m["steps"] == 4 and m["epochs_completed"] == 1
        assert "resumed from" in (tmp_path / "run/train.log").read_text()
        assert "at step 2 (epoch 0, batch 2)" in (tmp_path / "run/train.log").read_text()
        assert m["validation"] and np.isfinite(m["validation"][-1]["psnr_basecolor"])
        weights = tmp_path / "run/unet-rgb-lite.safetensors"
        out = get_predictor("unet-rgb", str(weights)).predict(ViewInput(*random_view(32, 32)))
        assert out["basecolor"].shape == (32, 32, 3)
        assert json.loads((tmp_path / "run/metrics.json").read_text())["steps"] == 4
        # A resume with nothing left to train reports the training that was done, not an empty one.
        again = train(dataclasses.replace(cfg, max_steps=4, resume=True))
        assert again["steps"] == 4 and again["validation"] == m["validation"]
        # (its training seconds are those recorded with the last checkpoint, before the final save and validation,
        # so not more than the first call's; their share of it depends on the machine's load)
        assert again["final_train_loss"] == m["final_train_loss"] and 0 < again["wall_s"] <= m["wall_s"]
        assert m["validation"][0]["step"] == 2 and m["validation"][-1]["step"] == 4  # the first call's is kept

    def test_fast_cpu_options_train(self, tmp_path, no_lpips):
        # bf16 autocast and channels-last memory train, checkpoint and resume like the defaults.
        data = write_dataset(tmp_path / "data")
        cfg = TrainConfig(data=str(data), out=str(tmp_path / "run"), max_steps=1, batch_size=2, crop=32, bf16=True,
                          channels_last=True, roughness_grad=1.0, metal_weight=3.0, val_every=0, device="cpu")
        assert train(cfg)["loss_terms"]["roughness_grad_l1"] == 0.5
        m = train(dataclasses.replace(cfg, max_steps=2, resume=True))
        assert m["steps"] == 2 and np.isfinite(m["final_train_loss"])

    def test_init_from_weights(self, tmp_path, no_lpips):
        data = write_dataset(tmp_path / "data")
        torch.manual_seed(5)
        start = build_model("unet-rgb")
        save_model(start, tmp_path / "start.safetensors", "unet-rgb")
        cfg = TrainConfig(data=str(data), out=str(tmp_path / "run"), arch="unet-rgb", epochs=1, max_steps=1,
                          batch_size=2, crop=32, lr=1e-9, init=str(tmp_path / "start.safetensors"), val_every=0)
        train(cfg)
        assert "initialized from" in (tmp_path / "run/train.log").read_text()
        tuned, _ = load_model(tmp_path / "run/unet-rgb-lite.safetensors", "unet-rgb")
        for a, b in zip(start.state_dict().values(), tuned.state_dict().values()):
            torch.testing.assert_close(a, b, atol=1e-6, rtol=0)  # one step at lr 1e-9 from the init
        cfg.out, cfg.init = str(tmp_path / "run2"), str(tmp_path / "missing.safetensors")
        with pytest.raises(FileNotFoundError, match="no unet-rgb weights"):
            train(cfg)

    def test_time_cap_counts_across_resumes(self, tmp_path, no_lpips):
        data = write_dataset(tmp_path / "data")
        cfg = TrainConfig(data=str(data), out=str(tmp_path / "run"), arch="unet-rgb", epochs=5, max_steps=50,
                          max_minutes=1e-4, batch_size=4, crop=32, val_every=0)
        assert train(cfg)["steps"] == 1  # a step takes longer than the 6 ms cap
        # Resumed with the same cap, the run is already out of time: no step more.
        assert train(dataclasses.replace(cfg, resume=True))["steps"] == 1

    def test_cosine_schedule(self, tmp_path):
        from mi_pipeline.svbrdf.train import learning_rate

        cfg = TrainConfig(data="", lr=1e-3, max_steps=1000, lr_schedule="cosine")
        lrs = [learning_rate(cfg, s) for s in range(1000)]
        assert lrs[0] == pytest.approx(1e-3 / 20) and lrs[19] == pytest.approx(1e-3)  # 2% = 20 warmup steps
        assert max(lrs) == pytest.approx(1e-3)
        assert all(a >= b for a, b in zip(lrs[19:], lrs[20:]))  # decays monotonically after the warmup
        assert learning_rate(cfg, 20 + 490) == pytest.approx(0.5e-3, rel=1e-2)  # half-way through the decay
        assert lrs[-1] < 1e-7
        assert learning_rate(TrainConfig(data="", lr=1e-3), 500) == 1e-3
        # Under a 10-minute cap the decay follows the clock when it is ahead of the steps.
        timed = dataclasses.replace(cfg, max_minutes=10.0)
        assert learning_rate(timed, 100, 300.0) == pytest.approx(0.5e-3)
        assert learning_rate(timed, 510, 60.0) == learning_rate(cfg, 510) and learning_rate(timed, 100, 600.0) == 0.0
        with pytest.raises(ValueError, match="needs max_steps"):
            train(TrainConfig(data=str(tmp_path), lr_schedule="cosine"))
        with pytest.raises(ValueError, match="unknown lr schedule 'step'"):
            train(TrainConfig(data=str(tmp_path), lr_schedule="step"))

    def test_rejects_unet_hf(self, tmp_path):
        with pytest.raises(ValueError, match="cannot train 'unet-hf'"):
            train(TrainConfig(data=str(tmp_path), arch="unet-hf"))


class TestBaseline:
    def test_removes_smooth_illumination(self):
        h, w = 64, 96
        shade = np.linspace(0.2, 1.0, w, dtype=np.float32)[None, :, None] * np.ones((h, 1, 1), np.float32)
        albedo = np.array([0.6, 0.4, 0.3], np.float32)
        rgb = linear_to_srgb(albedo * shade)
        out = estimate(rgb)

        def cv(a: np.ndarray) -> float:
            lum = a @ np.array([0.2126, 0.7152, 0.0722])
            return float(lum.std() / lum.mean())

        lin_in = albedo * shade
        assert cv(out["basecolor"]) < 0.5 * cv(lin_in)
        for k, v in out.items():
            assert np.isfinite(v).all() and v.min() >= 0 and v.max() <= 1, k
        assert out["metallic"].max() == 0.0


class TestUNetHF:
    @pytest.mark.parametrize("shapes", [[(64, 8, 8), (32, 16, 16)], [(32, 4, 4), (32, 8, 8), (16, 16, 16), (16, 5, 7)]])
    def test_forward(self, shapes, tmp_path):
        model = UNetHF([c for c, _, _ in shapes], "lite").eval()
        feats = [torch.randn(2, c, h, w) for c, h, w in shapes]
        with torch.no_grad():
            out = model(torch.randn(2, 5, 64, 64), feats)
        assert out.shape == (2, 5, 64, 64) and torch.isfinite(out).all()
        save_model(model, tmp_path / "hf.safetensors", "unet-hf")
        pred = get_predictor("unet-hf", str(tmp_path / "hf.safetensors"))
        view = random_view(40, 36)
        res = pred.predict(ViewInput(*view, hyperfeatures=[f[0].numpy() for f in feats]))
        assert res["basecolor"].shape == (40, 36, 3)
        with pytest.raises(ValueError, match="hyperfeatures"):
            pred.predict(ViewInput(*view))

    def test_gradients_reach_the_aggregator(self):
        model = UNetHF([8, 8], "lite")
        out = model(torch.randn(1, 5, 32, 32), [torch.randn(1, 8, 4, 4), torch.randn(1, 8, 8, 8)])
        out.square().mean().backward()
        assert model.aggregate.mix.grad is not None and model.aggregate.proj[0].weight.grad.abs().sum() > 0


class TestGenPercept:
    def test_missing_folder(self, tmp_path):
        with pytest.raises(FileNotFoundError, match=r"missing .*unet"):
            get_predictor("genpercept", str(tmp_path / "gp"))

    def test_tiny_components_through_the_loader(self, tmp_path):
        diffusers = pytest.importorskip("diffusers")
        from mi_pipeline.svbrdf.genpercept import GenPerceptHead, save_genpercept

        torch.manual_seed(0)
        unet = diffusers.UNet2DConditionModel(
            block_out_channels=(16, 32), layers_per_block=1, sample_size=16, in_channels=4, out_channels=4,
            down_block_types=("CrossAttnDownBlock2D", "DownBlock2D"), up_block_types=("UpBlock2D", "CrossAttnUpBlock2D"),
            cross_attention_dim=32, attention_head_dim=4, norm_num_groups=8,
        )
        vae = diffusers.AutoencoderKL(
            block_out_channels=[8, 16], in_channels=3, out_channels=3, latent_channels=4, norm_num_groups=4,
            down_block_types=["DownEncoderBlock2D"] * 2, up_block_types=["UpDecoderBlock2D"] * 2,
        )
        for geometry in (False, True):
            folder = tmp_path / f"gp{int(geometry)}"
            head = GenPerceptHead(vae.decoder.conv_out.in_channels, geometry=geometry)
            save_genpercept(folder, unet, vae, head, torch.randn(1, 8, 32))
            pred = get_predictor("genpercept", str(folder))
            out = pred.predict(ViewInput(*random_view(30, 26)))
            assert out["basecolor"].shape == (30, 26, 3) and out["metallic"].shape == (30, 26)
            assert all(np.isfinite(v).all() and v.min() >= 0 and v.max() <= 1 for v in out.values())
        (folder / "head.safetensors").unlink()
        with pytest.raises(FileNotFoundError, match="head.safetensors"):
            get_predictor("genpercept", str(folder))


def test_straight_through_decode_keeps_gradients_outside_range():
    from mi_pipeline.svbrdf.unet import decode_output

    raw = torch.tensor([-3.0, -0.5, 0.5, 3.0], requires_grad=True)
    y = decode_output(raw, straight_through=True)
    assert torch.equal(y, decode_output(raw.detach()))
    y.sum().backward()
    assert torch.allclose(raw.grad, torch.full((4,), 0.5))
    raw2 = raw.detach().clone().requires_grad_(True)
    decode_output(raw2).sum().backward()
    assert raw2.grad[0] == 0 and raw2.grad[3] == 0
