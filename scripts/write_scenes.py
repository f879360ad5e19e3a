"""Write every shipped procedural room as files under scenes/NAME/ (Mitsuba XML + PLY, glb, cameras.json).

The cameras are the room's 5-view schedule, so that ``mi-pipeline run scenes/NAME/scene.xml``
uses the same views as ``mi-pipeline run NAME``. Run from the repository root:
PYTHONPATH=. .venv/bin/python scripts/write_scenes.py [--out scenes]
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from mi_pipeline.camera import Camera, paper_schedule
from mi_pipeline.io.scene_files import write_scene_files
from mi_pipeline.render.freespace import FreeSpace
from mi_pipeline.scene.mesh import Scene
from mi_pipeline.scene.procedural import SCENES


def schedule(scene: Scene) -> list[Camera]:
    """The views stage's cameras for a shipped room (its first view, then the free-space schedule)."""
    return paper_schedule(scene.first_view, scene.target, free=FreeSpace(scene).free)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="scenes", help="folder to write NAME/ folders into")
    args = ap.parse_args()
    for name, build in SCENES.items():
        folder = Path(args.out) / name
        shutil.rmtree(folder, ignore_errors=True)
        scene = build(0)
        write_scene_files(folder, scene, schedule(scene))
        print(f"{folder}: {len(scene.faces)} triangles, {len(scene.part_names)} parts")


if __name__ == "__main__":
    main()
