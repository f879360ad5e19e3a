"""Every subcommand through ``main([...])``, bad input, and the run directory's integrity.

One tiny run is built once; tests that change a run work on a copy (``cp -a``), as a user would.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from mi_pipeline import cli
from mi_pipeline.io.rundir import RunDir

STAGE_ARGS = {
    "views": ["--res", "48", "48"],
    "generate": ["--prompt", "oak floor, white plaster walls", "--spp", "2"],
    "predict": ["--predictor", "oracle"],
    "bake": ["--size", "128"],
    "export": [],
    "relight": ["--frames", "3", "--env-frames", "1", "--res", "32", "32", "--spp", "2"],
    "evaluate": ["--flicker-frames", "3", "--flicker-res", "32", "32", "--atlas-views", "2"],
}


def main(*args: str | Path) -> int:
    return cli.main([str(a) for a in args])


def tree_digest(root: Path) -> str:
    """A hash of every file's path and bytes under ``root``."""
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        if p.is_file():
            h.update(str(p.relative_to(root)).encode())
            h.update(p.read_bytes())
    return h.hexdigest()


@pytest.fixture(scope="module")
def base(tmp_path_factory, mi) -> Path:
    """A finished tiny run made stage by stage through the CLI (each call's success path)."""
    run = tmp_path_factory.mktemp("cli") / "run"
    assert main("views", "bathroom", "--out", run, *STAGE_ARGS["views"]) == 0
    for stage in ("generate", "predict", "bake", "export", "relight", "evaluate"):
        assert main(stage, run, *STAGE_ARGS[stage]) == 0, stage
    return run


@pytest.fixture
def copy(base, tmp_path) -> Path:
    dst = tmp_path / "copy"
    shutil.copytree(base, dst)
    return dst


def metrics(run: Path) -> dict:
    return json.loads((run / "metrics.json").read_text())


class TestSuccessPaths:
    def test_stages_write_what_they_promise(self, base):
        for rel in ("run.json", "cameras.json", "scene/mesh.ply", "views/04/depth.exr", "views/04/rgb.png",
                    "views/04/gt_basecolor.exr", "views/04/basecolor.png", "gt/basecolor.png", "atlas/basecolor.png",
                    "export/scene.glb", "export/gt.glb", "report/model-viewer.min.js", "relit/light_002.png", "relit/turntable_light.mp4", "metrics.json",
                    "report.html"):
            assert (base / rel).is_file(), rel
        m = metrics(base)
        assert m["scored"] == {"generator": "render", "prompt": "oak floor, white plaster walls", "predictor": "oracle",
                               "atlas": {"backend": "drjit", "size": 128}, "has_gt": True}
        assert m["relit"]["frames"] == 4

    def test_run_and_rerun_is_skipped(self, tmp_path, mi):
        out = tmp_path / "run"
        args = ["run", "bathroom", "--out", out, "--predictor", "baseline", "--views.res", "40", "40", "--spp", "2",
                "--bake.size", "128", "--relight.frames", "2", "--relight.env-frames", "1", "--relight.res", "24", "24",
                "--relight.spp", "2", "--evaluate.flicker-frames", "0"]
        assert main(*args) == 0
        first = json.loads((out / "run.json").read_text())["stages"]
        assert main(*args) == 0
        again = json.loads((out / "run.json").read_text())["stages"]
        assert {k: v["finished"] for k, v in first.items()} == {k: v["finished"] for k, v in again.items()}
        assert metrics(out)["scored"]["predictor"] == "baseline" and "flicker" not in metrics(out)

    def test_scene_list_and_export(self, tmp_path, capsys):
        assert main("scene", "list") == 0
        assert "bedroom" in capsys.readouterr().out
        assert main("scene", "export", "kitchen", tmp_path / "k.glb") == 0
        assert (tmp_path / "k.glb").stat().st_size > 1000

    def test_dataset_and_train(self, tmp_path, mi, monkeypatch):
        monkeypatch.setenv("MI_PIPELINE_LPIPS_WEIGHTS", str(tmp_path / "none.pth"))
        data = tmp_path / "data"
        assert main("dataset", "--out", data, "--scenes", "2", "--views-per-scene", "2", "--res", "32", "32", "--spp", "2",
                    "--atlas-size", "64", "--no-progress") == 0
        assert [s["frames"] for s in json.loads((data / "dataset.json").read_text())["scenes"]] == [2, 2]
        out = tmp_path / "train"
        base = ["train", "--data", data, "--out", out, "--max-steps", "1", "--batch-size", "2", "--crop", "32"]
        assert main(*base) == 0
        assert (out / "unet-rgb-lite.safetensors").is_file()
        # A non-empty --out without --resume is refused; with it, training continues.
        assert main(*base[:-4], "--max-steps", "2", "--batch-size", "2", "--crop", "32") == 2
        assert main(*base[:-4], "--max-steps", "2", "--batch-size", "2", "--crop", "32", "--resume") == 0
        assert json.loads((out / "metrics.json").read_text())["steps"] == 2

    def test_benchmark(self, tmp_path, mi):
        assert main("benchmark", "--out", tmp_path, "--predictors", "oracle", "--res", "24", "--frames", "2",
                    "--spp", "2", "--atlas-size", "64") == 0
        assert (tmp_path / "benchmark.json").is_file() and (tmp_path / "tables.html").is_file()

    def test_demo_composes_a_run(self, monkeypatch, tmp_path):
        from mi_pipeline import pipeline

        seen = {}
        monkeypatch.setattr(pipeline, "run_all", lambda scene, out, cfg: seen.update(scene=scene, out=out, cfg=cfg))
        assert main("demo", "--out", tmp_path / "demo") == 0
        assert seen["scene"] == "bedroom" and seen["cfg"].generate.prompt == cli.DEMO_PROMPT
        assert seen["cfg"].predict.predictor == "unet-rgb"

    def test_help_shows_every_stage_with_defaults(self, capsys):
        assert main("run", "--help") == 0
        text = capsys.readouterr().out
        for option in ("--prompt", "--predictor", "--views.res", "--bake.size", "--bake.blend.sampling",
                       "--relight.frames", "--evaluate.flicker-frames", "--diffusers.steps"):
            assert option in text, option
        assert text.count("(default:") >= 25


BAD_INPUT = [
    (["bake", "{run}", "--size", "0"], "size must be >= 16"),
    (["relight", "{run}", "--frames", "0"], "frames must be >= 1"),
    (["relight", "{run}", "--spp", "0"], "spp must be >= 1"),
    (["generate", "{run}", "--spp", "0"], "spp must be >= 1"),
    (["predict", "{run}", "--weights", "{corrupt}"], "not a readable safetensors file"),
    (["predict", "{run}", "--device", "cuda"], "no CUDA"),
    (["predict", "{run}", "--predictor", "nope"], "unknown predictor 'nope'"),
    (["generate", "{run}", "--generator", "nope"], "unknown generator 'nope'"),
    (["bake", "{run}", "--blend.sampling", "cubic"], None),
    (["generate", "{run}", "--image-prompt", "{corrupt}"], "not a readable image"),
    (["views", "bathroom", "--out", "{run}", "--cameras", "{evil}"], "camera name '../evil' is not allowed"),
    (["evaluate", "{run}", "--flicker-frames", "1"], "flicker-frames must be 0 or >= 2"),
]


@pytest.mark.parametrize("args, needle", BAD_INPUT, ids=[" ".join(a[:1] + a[2:]) for a, _ in BAD_INPUT])
def test_bad_input_one_line_exit_2_run_unchanged(args, needle, copy, tmp_path, capsys):
    corrupt = tmp_path / "corrupt.png"
    corrupt.write_bytes(b"not an image at all")
    cams = json.loads((copy / "cameras.json").read_text())
    cams["cameras"][0]["name"] = "../evil"
    (tmp_path / "evil.json").write_text(json.dumps(cams))
    before = tree_digest(copy)
    capsys.readouterr()
    code = main(*(a.format(run=copy, corrupt=corrupt, evil=tmp_path / "evil.json") for a in args))
    err = capsys.readouterr().err
    assert code == 2
    if needle is not None:  # our own checks: one line; tyro's own parse errors come in its box
        assert needle in err and len(err.strip().splitlines()) == 1, err
    assert tree_digest(copy) == before
    assert not (copy.parent / "evil").exists()


def test_run_with_a_corrupt_image_prompt_leaves_nothing(tmp_path):
    (tmp_path / "corrupt.png").write_bytes(b"garbage")
    assert main("run", "bathroom", "--out", tmp_path / "r", "--image-prompt", tmp_path / "corrupt.png") == 2
    assert not (tmp_path / "r").exists()


class TestStaleness:
    def test_new_predictor_makes_atlas_stale_until_rebaked(self, copy, capsys):
        assert main("predict", copy, "--predictor", "baseline") == 0
        capsys.readouterr()
        assert main("evaluate", copy, *STAGE_ARGS["evaluate"]) == 2
        err = capsys.readouterr().err
        assert "'bake' output is stale" in err and f"mi-pipeline bake {copy}" in err
        # --force scores the stale files as they are, and says which predictor it scored.
        assert main("evaluate", copy, *STAGE_ARGS["evaluate"], "--force") == 0
        assert main("bake", copy, *STAGE_ARGS["bake"]) == 0
        assert main("export", copy) == 0
        assert main("relight", copy, *STAGE_ARGS["relight"]) == 0
        assert main("evaluate", copy, *STAGE_ARGS["evaluate"]) == 0
        m = metrics(copy)
        assert m["scored"]["predictor"] == "baseline" and m["mean"]["basecolor"]["psnr"] < 40

    def test_new_prompt_makes_relit_stale(self, copy, base):
        assert main("generate", copy, "--prompt", "black marble floor, red walls", "--spp", "2") == 0
        run = RunDir(copy)
        assert run.stale_reason("predict") is not None and run.stale_reason("relight") is not None
        for stage in ("predict", "bake", "export", "relight", "evaluate"):
            assert main(stage, copy, *STAGE_ARGS[stage]) == 0
        assert metrics(copy)["relit"]["psnr"] != metrics(base)["relit"]["psnr"]

    def test_a_code_change_reruns_the_stage(self, copy, monkeypatch):
        """Stage keys hash the package's code: outputs of an older version are never reported as current."""
        from mi_pipeline.io import rundir

        before = RunDir(copy).stage_info("export")
        monkeypatch.setattr(rundir, "code_version", lambda: "a later version")
        assert main("export", copy) == 0
        after = RunDir(copy).stage_info("export")
        assert after["key"] != before["key"] and after["finished"] >= before["finished"]
        assert main("export", copy) == 0 and RunDir(copy).stage_info("export") == after

    def test_code_version_follows_sources_not_caches(self, tmp_path):
        from mi_pipeline.io.rundir import code_version

        (tmp_path / "m.py").write_text("x = 1\n")
        (tmp_path / "__pycache__").mkdir()
        first = code_version(tmp_path)
        (tmp_path / "__pycache__" / "m.pyc").write_bytes(b"\0")
        code_version.cache_clear()
        assert code_version(tmp_path) == first
        (tmp_path / "m.py").write_text("x = 2\n")
        code_version.cache_clear()
        assert code_version(tmp_path) != first

    def test_fewer_relit_frames_leave_no_old_frames(self, copy):
        assert main("relight", copy, "--frames", "1", "--env-frames", "1", "--res", "32", "32", "--spp", "2") == 0
        assert sorted(p.name for p in (copy / "relit").glob("light_*.png")) == ["light_000.png"]
        assert main("evaluate", copy, *STAGE_ARGS["evaluate"]) == 0
        assert metrics(copy)["relit"]["frames"] == 2

    def test_images_generation_takes_the_ground_truth_away(self, copy, tmp_path, capsys):
        from mi_pipeline.io.images import write_png

        write_png(tmp_path / "v0.png", np.full((48, 48, 3), 0.5, np.float32))
        assert main("generate", copy, "--generator", "images", "--images", tmp_path / "v0.png") == 0
        assert not list(copy.glob("views/*/gt_*.exr")) and not (copy / "gt").exists()
        assert not list(copy.glob("views/*/rgb_hdr.exr"))
        capsys.readouterr()
        assert main("predict", copy, "--predictor", "oracle") == 2
        assert "no ground truth" in capsys.readouterr().err
        for stage, args in (("predict", ["--predictor", "baseline"]), ("bake", STAGE_ARGS["bake"]), ("export", []),
                            ("relight", STAGE_ARGS["relight"]), ("evaluate", STAGE_ARGS["evaluate"])):
            assert main(stage, copy, *args) == 0, stage
        m = metrics(copy)
        assert m["scored"]["has_gt"] is False and "mean" not in m and "relit" not in m
        assert set(m["flicker"]) == {"atlas"}
        assert not list((copy / "relit").glob("gt_*"))

    def test_a_crash_during_the_swap_leaves_old_or_nothing(self, copy, monkeypatch):
        import os

        from mi_pipeline.io import rundir

        calls = {"n": 0}
        real = os.replace

        def flaky(src, dst):
            calls["n"] += 1
            if calls["n"] == 3:
                raise OSError("disk full")
            real(src, dst)

        monkeypatch.setattr(rundir.os, "replace", flaky)
        with pytest.raises(OSError):
            with RunDir(copy).stage("bake", "new-key") as tmp:
                (tmp / "atlas").mkdir()
                for name in ("basecolor.png", "roughness.png", "metallic.png"):
                    (tmp / "atlas" / name).write_bytes(b"new")
        monkeypatch.setattr(rundir.os, "replace", real)
        run = RunDir(copy)
        assert run.manifest()["stages"]["bake"]["status"] == "swapping" and not run.stage_info("bake")
        # The next attempt removes both old and half-moved files before writing its own.
        with run.stage("bake", "again") as tmp:
            (tmp / "atlas").mkdir()
            (tmp / "atlas" / "basecolor.png").write_bytes(b"x")
        assert sorted(p.name for p in (copy / "atlas").iterdir()) == ["basecolor.png"]
        assert run.stage_info("bake")["files"] == ["atlas/basecolor.png"]

    def test_a_second_process_writing_the_run_is_refused(self, copy):
        """While another process writes the run (holds its lock), a stage is refused in one line before it touches
        RUN; once that process is gone the stage runs."""
        import subprocess
        import sys

        from mi_pipeline.io.rundir import RunError

        hold = ("import fcntl, os, sys, time; fcntl.flock(os.open(sys.argv[1], os.O_RDONLY), fcntl.LOCK_EX); "
                "print('held', flush=True); time.sleep(60)")
        holder = subprocess.Popen([sys.executable, "-c", hold, str(copy)], stdout=subprocess.PIPE, text=True)
        try:
            assert holder.stdout.readline().strip() == "held"
            before = (copy / "run.json").read_bytes()
            with pytest.raises(RunError, match="being written by another mi-pipeline process"):
                with RunDir(copy).stage("bake", "new-key") as tmp:
                    (tmp / "atlas").mkdir()
            assert (copy / "run.json").read_bytes() == before and not (copy / ".tmp-bake").exists()
        finally:
            holder.kill()
            holder.wait()
        with RunDir(copy).stage("bake", "after") as tmp:
            (tmp / "atlas").mkdir()
            (tmp / "atlas" / "basecolor.png").write_bytes(b"x")
        assert RunDir(copy).stage_info("bake")["key"] == "after"

    def test_stage_seconds_cover_the_work(self, base):
        stages = json.loads((base / "run.json").read_text())["stages"]
        # Rendering views and flicker frames is most of generate and evaluate: neither can take ~0 s.
        assert stages["generate"]["seconds"] > 0.2 and stages["evaluate"]["seconds"] > 0.2


class TestView:
    def test_without_a_browser_prints_the_path(self, base, monkeypatch, capsys):
        import webbrowser

        def none():
            raise webbrowser.Error("could not locate runnable browser")

        monkeypatch.setattr(webbrowser, "get", none)
        assert main("view", base) == 0
        assert capsys.readouterr().out.strip() == f"view: no browser found; the report is {(base / 'report.html').resolve()}"

    def test_with_a_browser_serves_the_run(self, base, monkeypatch, capsys):
        """The browser gets a localhost URL whose report and glb load; Ctrl-C stops the server."""
        import os
        import signal
        import threading
        import urllib.request
        import webbrowser

        fetched = {}

        class Browser:
            def open(self, url):
                def visit():
                    for rel in ("report.html", "export/scene.glb", "report/model-viewer.min.js"):
                        with urllib.request.urlopen(url.replace("report.html", rel), timeout=30) as r:
                            fetched[rel] = r.read()
                    os.kill(os.getpid(), signal.SIGINT)

                threading.Thread(target=visit, daemon=True).start()
                return True

        monkeypatch.setattr(webbrowser, "get", Browser)
        # A process started in the background by a non-interactive shell inherits SIGINT ignored.
        previous = signal.signal(signal.SIGINT, signal.default_int_handler)
        try:
            assert main("view", base) == 0
        finally:
            signal.signal(signal.SIGINT, previous)
        out = capsys.readouterr().out
        assert "http://127.0.0.1:" in out and "view: stopped" in out
        assert fetched["report.html"] == (base / "report.html").read_bytes()
        assert fetched["export/scene.glb"] == (base / "export/scene.glb").read_bytes()

    def test_no_report_is_one_line(self, tmp_path, capsys):
        assert main("view", tmp_path) == 2
        assert "report.html is missing: run `mi-pipeline evaluate" in capsys.readouterr().err
