"""scripts/train_default.sh runs end to end at a tiny size and its gate keeps what it must; scripts/train_gpu.sh
refuses to run without a GPU."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def test_train_gpu_needs_a_gpu(tmp_path):
    if shutil.which("nvidia-smi"):
        pytest.skip("this machine has nvidia-smi")
    env = {**os.environ, "GPU_CHECK_VENV": str(tmp_path / "venv")}
    r = subprocess.run(["bash", str(REPO / "scripts" / "train_gpu.sh"), str(tmp_path / "out")], env=env,
                       capture_output=True, text=True, timeout=60)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and lines[0].startswith("train_gpu: no NVIDIA GPU here")
    assert not (tmp_path / "venv").exists() and not (tmp_path / "out").exists()


def test_gate_rule(monkeypatch):
    """bench/gate.py keeps the previous weights when the candidate loses any val map, or the tool rooms'
    mean of a per-view map or of the relit PSNR by more than its margin; a tie passes, and the atlas
    and FLIP are only reported."""
    monkeypatch.syspath_prepend(str(REPO / "bench"))
    import gate

    val = {w: {k: {"psnr": 20.0} for k in gate.MAPS} for w in gate.NAMES}
    row = [20.0, 14.0, 18.0, 21.0, 15.0, 19.0, 17.0, 0.3]
    tool = {w: [list(row), list(row)] for w in gate.NAMES}
    assert gate.worse(val, tool) == []
    # A room 1 dB worse and another 1.5 dB better: the mean over rooms is better.
    tool["candidate"][0][1] -= 1.0
    tool["candidate"][1][1] += 1.5
    # Worse atlas and FLIP are not gated; a mean within the margin is a tie.
    tool["candidate"][0][3] -= 2.0
    tool["candidate"][1][7] += 0.2
    tool["candidate"][0][0] -= 1.9 * gate.MARGIN_DB
    assert gate.worse(val, tool) == []
    tool["candidate"][1][0] -= 0.2 * gate.MARGIN_DB
    tool["candidate"][1][6] -= 2.2 * gate.MARGIN_DB
    val["candidate"]["metallic"]["psnr"] -= 0.01
    assert gate.worse(val, tool) == ["val metallic", "tool-room view basecolor", "tool-room relit PSNR"]


def test_gate_ships_everything_calibrate_stored(tmp_path, monkeypatch):
    """What bench/gate.py ships carries the candidate's curves and part metal head, in float16."""
    monkeypatch.syspath_prepend(str(REPO / "bench"))
    import gate
    from safetensors import safe_open

    from mi_pipeline.svbrdf.calibration import CALIBRATION_KEYS
    from mi_pipeline.svbrdf.modelio import build_model, save_model

    candidate, shipped = tmp_path / "candidate.safetensors", tmp_path / "shipped.safetensors"
    save_model(build_model("unet-rgb"), candidate, "unet-rgb", metadata={k: f"{k} of the candidate" for k in CALIBRATION_KEYS})
    gate.ship(candidate, shipped)
    with safe_open(str(shipped), framework="pt") as f:
        meta, dtype = f.metadata(), f.get_tensor(next(iter(f.keys()))).dtype
    assert {k: meta[k] for k in CALIBRATION_KEYS} == {k: f"{k} of the candidate" for k in CALIBRATION_KEYS}
    assert str(dtype) == "torch.float16" and "part_metal" in CALIBRATION_KEYS


@pytest.mark.slow
def test_train_default_end_to_end(tmp_path):
    """Seven rooms (a val and a test room among them) at 32², two steps: every step of the recipe
    runs, and the gate (val split and the tool-written rooms) either keeps the previous weights or
    ships a loadable float16 unet-rgb."""
    from mi_pipeline.svbrdf.predictors import get_predictor

    ship = tmp_path / "shipped.safetensors"
    env = {**os.environ, "PY": sys.executable, "DS": str(tmp_path / "ds"), "RUN": str(tmp_path / "run"),
           "SCENES": "7", "VIEWS": "2", "RES": "32", "STEPS": "2", "CROP": "32", "SHIP_TO": str(ship),
           "MI_PIPELINE_LPIPS_WEIGHTS": str(tmp_path / "none.pth"), "PYTHONPATH": str(REPO)}
    r = subprocess.run(["bash", str(REPO / "scripts" / "train_default.sh")], cwd=REPO, env=env, capture_output=True,
                       text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    diagnosis = (tmp_path / "run" / "diagnose-candidate.md").read_text()
    assert "metal at 0.5" in diagnosis and "basecolor colour cast" in diagnosis
    assert "curves fitted on the val split" in (tmp_path / "run" / "calibrate.txt").read_text()
    assert "| unet-rgb |" in (tmp_path / "run" / "test_split-test-candidate.md").read_text()
    # The gate reads the val figures step 4 wrote beside its table.
    val = json.loads((tmp_path / "run" / "test_split-val-candidate.json").read_text())["unet-rgb"]
    assert f"| {val['basecolor']['psnr']:.2f} |" in (tmp_path / "run" / "test_split-val-candidate.md").read_text()
    # The gate also scored both weights on the tool-written rooms.
    gate = (tmp_path / "run" / "gate.md").read_text()
    assert gate.count("tool-written rooms per view") == 2 and gate.count("| mean |") == 2
    # Two steps rarely beat the shipped model: either it is kept (and said so) or shipped and loadable.
    assert ("kept the previous weights" in r.stdout) != ship.is_file()
    if ship.is_file():
        assert get_predictor("unet-rgb", weights=str(ship)) is not None
    assert (REPO / "mi_pipeline/svbrdf/weights/unet-rgb-lite.safetensors").stat().st_size > 1e6
