"""Third-party predictors and generators: a tiny plugin distribution found through its entry points.

The distribution is a folder on ``sys.path`` holding a module and its ``*.dist-info`` (what
``pip install`` leaves), used by a fresh ``mi-pipeline`` process as a user's venv would be.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

PLUGIN = '''
import numpy as np

from mi_pipeline.generate.protocol import GeneratorBase
from mi_pipeline.registry import GENERATORS


class FlatGrey:
    """flat-grey: mid-grey basecolor, rough, no metal (a third-party predictor)."""

    registry_entry = {"inputs": ("rgb",)}

    def __init__(self, name="flat-grey", weights=None, device="cpu"):
        self.name = name

    def predict(self, view):
        h, w = view.rgb.shape[:2]
        return {"basecolor": np.full((h, w, 3), 0.2, np.float32), "roughness": np.full((h, w), 0.8, np.float32),
                "metallic": np.zeros((h, w), np.float32)}


@GENERATORS.register("flat-colour")
class FlatColour(GeneratorBase):
    """flat-colour: every pixel one colour (a third-party generator)."""

    name = "flat-colour"

    @classmethod
    def from_config(cls, config, scene):
        return cls()

    def first(self, view):
        h, w = view.gbuffers.depth.shape
        return np.full((h, w, 3), (0.6, 0.4, 0.2), np.float32)

    def inpaint(self, view, image, known):
        return np.where(known[..., None], image, self.first(view))
'''


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """A folder holding the installed plugin distribution ``mi-tiny-plugin``."""
    root = tmp_path_factory.mktemp("site")
    (root / "mi_tiny_plugin.py").write_text(PLUGIN)
    info = root / "mi_tiny_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: mi-tiny-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[mi_pipeline.predictors]\nflat-grey = mi_tiny_plugin:FlatGrey\n\n"
                                           "[mi_pipeline.generators]\nflat-colour = mi_tiny_plugin\n")
    return root


def cli(site: Path, *args: str | Path) -> subprocess.CompletedProcess:
    repo = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(repo), str(site)]), "COLUMNS": "200"}
    return subprocess.run([sys.executable, "-m", "mi_pipeline.cli", *map(str, args)], capture_output=True, text=True,
                          env=env, timeout=600)


def test_plugin_is_listed_in_help(site):
    r = cli(site, "predict", "--help")
    assert r.returncode == 0, r.stderr
    assert "flat-grey" in r.stdout and "marigold-iid" in r.stdout
    r = cli(site, "generate", "--help")
    assert r.returncode == 0 and "flat-colour" in r.stdout, r.stderr


def test_plugin_runs_through_run(site, tmp_path, mi):
    out = tmp_path / "run"
    r = cli(site, "run", "bathroom", "--out", out, "--generator", "flat-colour", "--predictor", "flat-grey",
            "--views.res", "32", "32", "--bake.size", "64", "--relight.frames", "1", "--relight.env-frames", "1",
            "--relight.res", "32", "32", "--relight.spp", "1", "--evaluate.flicker-frames", "0")
    assert r.returncode == 0, r.stderr[-2000:]
    m = json.loads((out / "metrics.json").read_text())
    assert m["scored"]["predictor"] == "flat-grey" and m["scored"]["generator"] == "flat-colour"
    from mi_pipeline.io.images import read_png

    assert abs(read_png(out / "views/00/rgb.png")[5, 5] - (0.6, 0.4, 0.2)).max() < 1 / 255
    assert abs(read_png(out / "views/03/roughness.png") - 0.8).max() < 1 / 255


def test_plugin_is_absent_without_the_distribution(tmp_path):
    r = cli(tmp_path, "predict", "--help")
    assert r.returncode == 0 and "flat-grey" not in r.stdout
