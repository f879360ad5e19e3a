"""bench/gpu_check.sh refuses to run without a GPU: one line on stderr, nothing installed."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "bench" / "gpu_check.sh"


def _run(path: str, out: Path) -> subprocess.CompletedProcess:
    return subprocess.run(["/bin/bash", str(SCRIPT), str(out)], capture_output=True, text=True, timeout=30,
                          env={**os.environ, "PATH": path})


@pytest.mark.parametrize("fake_smi", [None, "echo 'No devices were found'; exit 6"], ids=["no-nvidia-smi", "no-device"])
def test_no_gpu_fails_with_one_line(tmp_path, fake_smi):
    bindir = tmp_path / "bin"
    bindir.mkdir()
    if fake_smi is not None:
        smi = bindir / "nvidia-smi"
        smi.write_text(f"#!/bin/bash\n{fake_smi}\n")
        smi.chmod(0o755)
    out = tmp_path / "out"
    r = _run(str(bindir), out)
    assert r.returncode == 2
    assert r.stdout == ""
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("gpu_check: no NVIDIA GPU here")
    assert not out.exists()


def test_no_cuda_backend_fails_with_one_line(tmp_path):
    # nvidia-smi lists a GPU, but Dr.Jit (this venv, installed as it is) finds no CUDA driver.
    pytest.importorskip("drjit")
    import drjit as dr

    if dr.has_backend(dr.JitBackend.CUDA):
        pytest.skip("this machine has a working CUDA backend")
    bindir = tmp_path / "bin"
    bindir.mkdir()
    smi = bindir / "nvidia-smi"
    smi.write_text("#!/bin/bash\necho 'GPU 0: Fake GPU (UUID: GPU-0)'\n")
    smi.chmod(0o755)
    out = tmp_path / "out"
    venv = Path(sys.executable).parent.parent  # the environment running this test
    r = subprocess.run(["/bin/bash", str(SCRIPT), str(out)], capture_output=True, text=True, timeout=120,
                       env={**os.environ, "PATH": f"{bindir}:{os.environ['PATH']}", "GPU_CHECK_VENV": str(venv),
                            "GPU_CHECK_SKIP_INSTALL": "1"})
    assert r.returncode == 3
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("gpu_check: Dr.Jit finds no CUDA backend")
    assert (out / "summary.txt").is_file()
