"""Scenes: the triangle-mesh data model, loaders, procedural rooms and the UV atlas."""

from mi_pipeline.scene.mesh import Scene, SceneError

__all__ = ["Scene", "SceneError"]
