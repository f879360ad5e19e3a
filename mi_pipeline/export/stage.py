"""The ``export`` stage: RUN/export/scene.glb, scene.obj (+ .mtl, maps), scene.xml (+ mesh.ply, maps), gt.glb (when GT exists)."""

from __future__ import annotations

from pathlib import Path

from mi_pipeline.export.gltf import gltf_cameras, write_glb
from mi_pipeline.export.mitsuba_xml import constant_emitter_xml, write_mitsuba_xml
from mi_pipeline.export.obj import write_obj
from mi_pipeline.io.ply import write_ply
from mi_pipeline.io.rundir import RunDir, hash_inputs
from mi_pipeline.io.scene_files import read_scene
from mi_pipeline.io.views import read_maps
from mi_pipeline.io.cameras import read_cameras_file


def run_export(run_root: str | Path, force: bool = False) -> RunDir:
    """Export the atlas (refined when the refine stage ran, else baked) on the scene mesh in three formats,
    and the GT atlas as gt.glb when the run has one."""
    run = RunDir(run_root)
    folder, inputs = run.atlas_source(force)
    has_gt = bool(run.stage_info("generate").get("config", {}).get("has_gt"))
    if has_gt:
        inputs["generate"] = run.require("generate", "gt/basecolor.png", force=force)
    key = hash_inputs({"inputs": inputs})
    if run.is_current("export", key):
        return run
    with run.stage("export", key, inputs=inputs) as tmp:
        scene = read_scene(run.scene_dir)
        maps = read_maps(folder)
        cams = read_cameras_file(run.cameras_path)
        gltf_cams = gltf_cameras(cams)
        out = tmp / "export"
        out.mkdir()
        bc, r, m = maps["basecolor"], maps["roughness"], maps["metallic"]
        write_glb(out / "scene.glb", scene.vertices, scene.faces, scene.uv, bc, r, m, scene.normals, cameras=gltf_cams)
        if has_gt:
            gt = read_maps(run.root / "gt")
            write_glb(out / "gt.glb", scene.vertices, scene.faces, scene.uv, gt["basecolor"], gt["roughness"], gt["metallic"],
                      scene.normals, cameras=gltf_cams)
        # The OBJ writer puts basecolor/roughness/metallic.png beside it; the XML reuses them.
        write_obj(out / "scene.obj", scene.vertices, scene.faces, scene.uv, bc, r, m, scene.normals)
        write_ply(out / "mesh.ply", scene.vertices, scene.faces, scene.uv, scene.normals)
        c0 = cams[0]
        write_mitsuba_xml(out / "scene.xml", "mesh.ply", "basecolor.png", "roughness.png", "metallic.png",
                          constant_emitter_xml(1.0), c0.to_world, c0.fov_x_deg, c0.width, c0.height)
    return run
