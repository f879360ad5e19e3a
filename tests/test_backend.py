"""The Mitsuba backend: variant choice, libLLVM discovery and its error line."""

from __future__ import annotations

import os
import subprocess
import sys

from mi_pipeline import backend


def test_finds_a_usable_libllvm(mi):
    path = backend.find_libllvm()
    assert path is not None and os.path.isfile(path)
    assert mi.variant() in ("llvm_ad_rgb", "cuda_ad_rgb")


def test_no_libllvm_gives_one_line(monkeypatch, tmp_path):
    # A child process with no LLVM on the search path and the variant forced to LLVM.
    code = ("import sys; from mi_pipeline import backend; backend._SEARCH = (); "
            "sys.argv = ['mi-pipeline', 'views', 'bedroom', '--out', sys.argv[1]]; "
            "from mi_pipeline.cli import main; sys.exit(main())")
    env = {k: v for k, v in os.environ.items() if k != "DRJIT_LIBLLVM_PATH"}
    env["MI_PIPELINE_VARIANT"] = "llvm_ad_rgb"
    r = subprocess.run([sys.executable, "-c", code, str(tmp_path / "run")], capture_output=True, text=True, env=env)
    assert r.returncode == 2
    assert "apt-get install libllvm19" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "run").exists()


def test_unknown_variant_is_refused():
    code = "from mi_pipeline.cli import main; import sys; sys.exit(main(['views', 'bedroom', '--out', '/nonexistent/x']))"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env={**os.environ, "MI_PIPELINE_VARIANT": "nope_rgb"})
    assert r.returncode == 2 and "nope_rgb" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_jit_array_is_an_aligned_copy(mi):
    import numpy as np

    src = np.arange(1001, dtype=np.float64)[1:]
    x = backend.jit_array(src)
    assert isinstance(x, mi.Float) and np.array_equal(np.asarray(x), src.astype(np.float32))
    src[0] = -1.0  # a copy: the input may change afterwards
    assert float(np.asarray(x)[0]) == 1.0
    u = backend.jit_array([[1, 2], [3, 4]], "uint32")
    assert isinstance(u, mi.UInt32) and np.asarray(u).tolist() == [1, 2, 3, 4]
