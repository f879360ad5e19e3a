"""The diffusers generator with tiny random components saved and loaded through the real loaders.

The model tree is built in code the way diffusers' own pipeline tests do
(``get_dummy_components``), written with ``save_pretrained`` in the layout of
``$MI_PIPELINE_MODELS`` and loaded back with ``local_files_only=True``.
"""

from __future__ import annotations

import json
import logging
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from scipy import ndimage

pytest.importorskip("diffusers")
pytest.importorskip("transformers")

from mi_pipeline.camera import paper_schedule  # noqa: E402
from mi_pipeline.generate import diffusers_gen  # noqa: E402
from mi_pipeline.generate.diffusers_gen import MODELS_ENV, DiffusersGenerator  # noqa: E402
from mi_pipeline.generate.hyperfeatures_hook import load_hyperfeatures, save_hyperfeatures  # noqa: E402
from mi_pipeline.generate.progressive import run_progressive  # noqa: E402
from mi_pipeline.generate.protocol import ViewConditions  # noqa: E402

W, H = 64, 48
CROSS = 32  # text hidden size = UNet cross-attention dim = CLIP image projection dim


def _tokenizer(folder: Path) -> None:
    """A CLIP BPE tokenizer over single letters (no merges), saved to ``folder``."""
    from transformers import CLIPTokenizer

    letters = [chr(c) for c in range(ord("a"), ord("z") + 1)]
    vocab = {"<|startoftext|>": 0, "!": 1, "<|endoftext|>": 2}
    for tok in letters + [c + "</w>" for c in letters]:
        vocab[tok] = len(vocab)
    tmp = folder.parent / "tok_src"
    tmp.mkdir(parents=True, exist_ok=True)
    (tmp / "vocab.json").write_text(json.dumps(vocab))
    (tmp / "merges.txt").write_text("#version: 0.2\n")
    CLIPTokenizer(str(tmp / "vocab.json"), str(tmp / "merges.txt"), model_max_length=77).save_pretrained(str(folder))


def _controlnet(unet, seed: int):
    """A ControlNet copied from ``unet`` whose zero convolutions are made random (so controls matter)."""
    from diffusers import ControlNetModel

    torch.manual_seed(seed)
    cn = ControlNetModel.from_unet(unet, conditioning_embedding_out_channels=(16, 32))
    for p in list(cn.controlnet_down_blocks.parameters()) + list(cn.controlnet_mid_block.parameters()):
        torch.nn.init.normal_(p, std=0.05)
    return cn


def _ip_adapter(unet, folder: Path) -> None:
    """A tiny IP-Adapter (image projection + per-cross-attention k/v) and CLIP image encoder."""
    from safetensors.torch import save_file
    from transformers import CLIPVisionConfig, CLIPVisionModelWithProjection

    torch.manual_seed(7)
    CLIPVisionModelWithProjection(CLIPVisionConfig(
        hidden_size=32, projection_dim=CROSS, num_hidden_layers=2, num_attention_heads=4, intermediate_size=37,
        image_size=32, patch_size=8)).save_pretrained(str(folder / "image_encoder"))
    state = {"image_proj.proj.weight": torch.randn(4 * CROSS, CROSS) * 0.1, "image_proj.proj.bias": torch.zeros(4 * CROSS),
             "image_proj.norm.weight": torch.ones(CROSS), "image_proj.norm.bias": torch.zeros(CROSS)}
    # The original key numbering: 1, 3, 5, ... over the cross-attention processors in UNet order.
    key_id = 1
    for name in unet.attn_processors:
        if name.endswith("attn2.processor"):
            block = name.split(".")[0]
            widths = unet.config.block_out_channels
            hidden = widths[-1] if block == "mid_block" else (
                widths[int(name.split(".")[1])] if block == "down_blocks" else widths[::-1][int(name.split(".")[1])])
            for k in ("to_k_ip", "to_v_ip"):
                state[f"ip_adapter.{key_id}.{k}.weight"] = torch.randn(hidden, CROSS) * 0.1
            key_id += 2
    save_file(state, str(folder / "ip-adapter_sd15.safetensors"))


@pytest.fixture(scope="module", autouse=True)
def one_thread():
    """One torch thread: on these tiny tensors the thread pool only adds synchronisation (20x slower on a busy machine)."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


@pytest.fixture(scope="module")
def models(tmp_path_factory) -> Path:
    """$MI_PIPELINE_MODELS-style tree of tiny random models."""
    from diffusers import AutoencoderKL, PNDMScheduler, UNet2DConditionModel
    from transformers import CLIPTextConfig, CLIPTextModel

    root = tmp_path_factory.mktemp("models")
    sd = root / "sd15"
    torch.manual_seed(0)
    unet = UNet2DConditionModel(
        block_out_channels=(16, 32), layers_per_block=1, sample_size=32, in_channels=4, out_channels=4,
        down_block_types=("CrossAttnDownBlock2D", "DownBlock2D"), up_block_types=("UpBlock2D", "CrossAttnUpBlock2D"),
        cross_attention_dim=CROSS, attention_head_dim=4, norm_num_groups=8)
    unet.save_pretrained(str(sd / "unet"))
    for sub, seed in (("controlnet-depth", 1), ("controlnet-lineart", 2), ("controlnet-inpaint", 3)):
        _controlnet(unet, seed).save_pretrained(str(root / sub))
    torch.manual_seed(4)
    AutoencoderKL(block_out_channels=[8, 16], in_channels=3, out_channels=3, latent_channels=4, norm_num_groups=4,
                  down_block_types=["DownEncoderBlock2D"] * 2, up_block_types=["UpDecoderBlock2D"] * 2,
                  ).save_pretrained(str(sd / "vae"))
    torch.manual_seed(5)
    text = CLIPTextConfig(bos_token_id=0, eos_token_id=2, pad_token_id=2, hidden_size=CROSS, intermediate_size=37,
                          num_attention_heads=4, num_hidden_layers=2, vocab_size=64)
    CLIPTextModel(text).save_pretrained(str(sd / "text_encoder"))
    _tokenizer(sd / "tokenizer")
    # Stable Diffusion 1.5's own scheduler config (PNDM), which the generator turns into DDIM / UniPC.
    PNDMScheduler(beta_start=0.00085, beta_end=0.012, beta_schedule="scaled_linear", skip_prk_steps=True,
                  steps_offset=1, set_alpha_to_one=False).save_pretrained(str(sd / "scheduler"))
    _ip_adapter(unet, root / "ip-adapter-tiny")
    return root


@pytest.fixture(scope="module")
def views(mi) -> list[ViewConditions]:
    """The bathroom's first two views of the paper schedule at 64x48."""
    from mi_pipeline.render import mitsuba_scene
    from mi_pipeline.render.gbuffers import render_gbuffers
    from mi_pipeline.scene.procedural import SCENES

    scene = SCENES["bathroom"](0)
    mi_scene = mitsuba_scene.scene(scene)
    cams = paper_schedule(scene.first_view.with_size(W, H), scene.target)[:2]
    return [ViewConditions(c, render_gbuffers(mi_scene, scene, c), i) for i, c in enumerate(cams)]


@pytest.fixture
def env(models, monkeypatch) -> Path:
    monkeypatch.setenv(MODELS_ENV, str(models))
    return models


def _gen(**kw) -> DiffusersGenerator:
    return DiffusersGenerator.from_folders(**{"prompt": "a bright bathroom", "steps": 2, "size": 64, "device": "cpu", **kw})


class Recorder:
    """Wraps a generator and keeps the arguments of its inpaint calls."""

    def __init__(self, gen: DiffusersGenerator) -> None:
        self.gen, self.name, self.calls = gen, gen.name, []

    def first(self, view):
        return self.gen.first(view)

    def inpaint(self, view, image, known):
        self.calls.append((image, known))
        return self.gen.inpaint(view, image, known)


class TestGenerate:
    def test_two_views(self, env, views, caplog):
        with caplog.at_level(logging.INFO, logger=diffusers_gen.__name__):
            gen = Recorder(_gen(hyperfeatures=True))
        assert sum("text prompt only" in r.message for r in caplog.records) == 1
        out = run_progressive(gen, views)
        for o in out:
            assert o.rgb.shape == (H, W, 3) and o.rgb.dtype == np.float32
            assert np.isfinite(o.rgb).all() and o.rgb.min() >= 0 and o.rgb.max() <= 1
        image, known = gen.calls[0]
        assert 0.1 < known.mean() < 0.95
        np.testing.assert_array_equal(out[1].rgb[known], image[known])
        np.testing.assert_array_equal(out[1].known, known)

    def test_same_seed_same_images(self, env, views):
        a = [o.rgb for o in run_progressive(_gen(seed=3), views)]
        b = [o.rgb for o in run_progressive(_gen(seed=3), views)]
        for x, y in zip(a, b):
            np.testing.assert_array_equal(x, y)
        assert np.abs(a[0] - _gen(seed=4).first(views[0])).max() > 1e-3

    def test_resized_generation(self, env, views):
        """A generation size unlike the view's: the image comes back at the view's size."""
        gen = _gen(size=32)
        assert gen._gen_size(H, W) == (24, 32)
        assert gen.first(views[0]).shape == (H, W, 3)

    def test_latent_blending_keeps_known_cells(self, env, views):
        """The final latents equal the known image's latents on the cells fully inside the eroded known region."""
        gen = _gen(erode_px=2)
        first = gen.first(views[0])
        known = views[1].gbuffers.mask.copy()
        known[:, : W // 2] = False
        seen = {}
        encode, decode = gen.vae.encode, gen.vae.decode
        gen.vae.encode = lambda x: seen.setdefault("enc", encode(x))
        gen.vae.decode = lambda z, **kw: (seen.setdefault("dec", z), decode(z, **kw))[1]
        gen.inpaint(views[1], first, known)
        x0 = seen["enc"].latent_dist.mean * gen.vae.config.scaling_factor
        z = seen["dec"] * gen.vae.config.scaling_factor
        eroded = ndimage.binary_erosion(known, np.ones((5, 5), bool), border_value=1)
        f = gen.vae_factor
        cells = eroded.reshape(H // f, f, W // f, f).all(axis=(1, 3))
        assert cells.any() and not cells.all()
        same = (torch.abs(z - x0).amax(dim=1)[0] < 1e-5).numpy()
        np.testing.assert_array_equal(same[cells], True)
        assert not same[~cells].all()

    def test_unipc(self, env, views):
        img = _gen(scheduler="unipc").first(views[0])
        assert np.isfinite(img).all()
        with pytest.raises(ValueError, match="unknown scheduler"):
            _gen(scheduler="euler")


class TestHyperfeatures:
    def test_capture_and_unet_hf(self, env, views, tmp_path):
        from mi_pipeline.svbrdf.hyperfeatures import UNetHF

        gen = _gen(steps=3, hyperfeatures=True)
        run_progressive(gen, views)
        assert gen.decoder_channels == (32, 32, 16, 16)
        # Latents are 24x32 (VAE factor 2); the first up block runs at half of that.
        shapes = [(1, 32, 12, 16)] * 2 + [(1, 16, 24, 32)] * 2
        for v in views:
            feats = gen.features[v.camera.name]
            assert [tuple(f.shape) for f in feats] == shapes * 3
            assert all(torch.isfinite(f).all() for f in feats)
            assert gen.feature_timesteps[v.camera.name] == gen.scheduler.timesteps.tolist()
        assert gen.feature_channels == (32, 32, 16, 16) * 3
        model = UNetHF(gen.feature_channels, preset="lite")
        y = model(torch.zeros(1, 5, 64, 64), [f.float() for f in gen.features[views[1].camera.name]])
        assert y.shape == (1, 5, 64, 64) and torch.isfinite(y).all()

        path = tmp_path / "views" / "01" / "hyperfeatures.safetensors"
        name = views[1].camera.name
        save_hyperfeatures(path, gen.features[name], gen.feature_timesteps[name], len(gen.decoder_channels))
        feats, ts, layers = load_hyperfeatures(path)
        assert ts == gen.feature_timesteps[name] and layers == 4
        for a, b in zip(feats, gen.features[name]):
            torch.testing.assert_close(a, b, rtol=0, atol=0)

    def test_chosen_timesteps(self, env, views):
        gen = _gen(steps=4, hyperfeatures=[990, 10])
        gen.first(views[0])
        ts = gen.scheduler.timesteps.tolist()
        assert gen.feature_timesteps[views[0].camera.name] == [ts[0], ts[-1]]
        assert len(gen.features[views[0].camera.name]) == 2 * 4
        with pytest.raises(ValueError, match="distinct steps"):
            _gen(steps=2, hyperfeatures=[990, 980]).first(views[0])

    def test_off_by_default(self, env, views):
        gen = _gen()
        gen.first(views[0])
        assert gen.features == {}

    def test_bad_count(self, tmp_path):
        with pytest.raises(ValueError, match="2 timesteps x 4 layers"):
            save_hyperfeatures(tmp_path / "h.safetensors", [torch.zeros(1, 1, 1, 1)] * 3, [1, 2], 4)
        with pytest.raises(FileNotFoundError, match="no hyperfeatures file"):
            load_hyperfeatures(tmp_path / "none.safetensors")


class TestIPAdapter:
    def test_image_prompt(self, env, views, tmp_path):
        from mi_pipeline.io.images import write_png

        prompt_png = tmp_path / "example.png"
        write_png(prompt_png, np.random.default_rng(0).random((40, 50, 3)))
        plain = _gen(ip_adapter=env / "ip-adapter-tiny")
        ip = _gen(ip_adapter=env / "ip-adapter-tiny", image_prompt=str(prompt_png))
        a, b = plain.first(views[0]), ip.first(views[0])
        assert np.isfinite(b).all() and np.abs(a - b).max() > 1e-3
        # Without an image the IP-Adapter tokens are switched off: the same image as with no adapter at all.
        np.testing.assert_array_equal(a, _gen().first(views[0]))
        out = run_progressive(ip, views)
        assert np.isfinite(out[1].rgb).all()

    def test_default_folder_used(self, env, views, tmp_path, monkeypatch):
        root = tmp_path / "models"
        shutil.copytree(env, root, ignore=shutil.ignore_patterns("ip-adapter-tiny"))
        shutil.copytree(env / "ip-adapter-tiny", root / "ip-adapter")
        monkeypatch.setenv(MODELS_ENV, str(root))
        assert _gen().image_encoder is not None


def test_models_given_in_code_match_the_folders(env, views):
    """The generator runs whatever models it is handed; from_folders only loads them first."""
    models = diffusers_gen.load_models()
    direct = DiffusersGenerator(models, prompt="a bright bathroom", steps=2, size=64, device="cpu").first(views[0])
    np.testing.assert_array_equal(direct, _gen().first(views[0]))


class TestErrors:
    def _one_line(self, e: pytest.ExceptionInfo) -> str:
        msg = str(e.value)
        assert "\n" not in msg
        return msg

    def test_missing_controlnet(self, env, tmp_path, monkeypatch):
        root = tmp_path / "models"
        shutil.copytree(env, root, ignore=shutil.ignore_patterns("controlnet-lineart"))
        monkeypatch.setenv(MODELS_ENV, str(root))
        with pytest.raises(FileNotFoundError) as e:
            _gen()
        msg = self._one_line(e)
        assert "ControlNet v1.1 lineart" in msg and str(root / "controlnet-lineart") in msg

    def test_missing_sd_part(self, env, tmp_path):
        sd = tmp_path / "sd15"
        shutil.copytree(env / "sd15", sd, ignore=shutil.ignore_patterns("vae"))
        with pytest.raises(FileNotFoundError) as e:
            _gen(model_dir=sd)
        msg = self._one_line(e)
        assert "Stable Diffusion 1.5" in msg and str(sd) in msg and "vae" in msg

    def test_not_configured(self, monkeypatch):
        monkeypatch.delenv(MODELS_ENV, raising=False)
        with pytest.raises(FileNotFoundError) as e:
            _gen()
        assert MODELS_ENV in self._one_line(e)

    def test_missing_ip_adapter(self, env, tmp_path):
        with pytest.raises(FileNotFoundError) as e:
            _gen(ip_adapter=tmp_path / "nope")
        assert "IP-Adapter" in self._one_line(e)

    def test_missing_package(self, monkeypatch):
        monkeypatch.setitem(sys.modules, "diffusers", None)
        with pytest.raises(ImportError, match=r"pip install 'mi_pipeline\[diffusion\]'"):
            diffusers_gen.DiffusersGenerator.from_folders(model_dir="/nonexistent")
