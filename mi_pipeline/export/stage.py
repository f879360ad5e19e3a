"""The ``export`` stage: RUN/export/scene.glb, scene.obj (+ .mtl, maps), scene.xml (+ mesh.ply, maps)."""

from __future__ import annotations

from pathlib import Path

from mi_pipeline.camera import to_gltf
from mi_pipeline.export.gltf import write_glb
from mi_pipeline.export.mitsuba_xml import constant_emitter_xml, write_mitsuba_xml
from mi_pipeline.export.obj import write_obj
from mi_pipeline.io.ply import write_ply
from mi_pipeline.io.rundir import RunDir, hash_inputs
from mi_pipeline.io.scene_files import read_scene
from mi_pipeline.io.views import read_maps
from mi_pipeline.io.cameras import read_cameras_file


def run_export(run_root: str | Path, force: bool = False) -> RunDir:
    """Export the baked atlas on the scene mesh in three formats."""
    run = RunDir(run_root)
    inputs = {"bake": run.require("bake", "atlas/basecolor.png", force=force)}
    key = hash_inputs({"inputs": inputs})
    if run.is_current("export", key):
        return run
    with run.stage("export", key, inputs=inputs) as tmp:
        scene = read_scene(run.scene_dir)
        maps = read_maps(run.root / "atlas")
        cams = read_cameras_file(run.cameras_path)
        gltf_cams = []
        for c in cams:
            node, persp = to_gltf(c)
            gltf_cams.append((c.name, node, persp["yfov"], persp["aspectRatio"]))
        out = tmp / "export"
        out.mkdir()
        bc, r, m = maps["basecolor"], maps["roughness"], maps["metallic"]
        write_glb(out / "scene.glb", scene.vertices, scene.faces, scene.uv, bc, r, m, scene.normals, cameras=gltf_cams)
        # The OBJ writer puts basecolor/roughness/metallic.png beside it; the XML reuses them.
        write_obj(out / "scene.obj", scene.vertices, scene.faces, scene.uv, bc, r, m, scene.normals)
        write_ply(out / "mesh.ply", scene.vertices, scene.faces, scene.uv, scene.normals)
        c0 = cams[0]
        write_mitsuba_xml(out / "scene.xml", "mesh.ply", "basecolor.png", "roughness.png", "metallic.png",
                          constant_emitter_xml(1.0), c0.to_world, c0.fov_x_deg, c0.width, c0.height)
    return run
