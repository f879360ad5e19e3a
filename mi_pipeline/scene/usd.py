"""Read USD stages (.usd, .usda, .usdc, .usdz: Apple RoomPlan, Blender, Omniverse, Houdini) with Pixar's ``pxr``.

Every visible ``UsdGeom.Mesh`` (instance proxies included, ``guide`` purpose left out) becomes
one part per material subset (``GeomSubset`` of family ``materialBind``), named by
:func:`~mi_pipeline.scene.mesh.part_label` from the mesh's object (:func:`object_name`) and its
bound material; polygons are fanned into triangles; points go to the world frame of the stage;
``st`` texture coordinates (vertex or face-varying, indexed or not) are kept. Each instance of a
``UsdGeom.PointInstancer`` (Houdini's and Omniverse's scattered copies) adds its prototype's meshes
where it stands; a prototype is not drawn at its own place. The stage is read at its earliest time
sample (an animated export's first frame). Perspective ``UsdGeom.Camera`` prims become cameras.
The stage's ``upAxis`` and ``metersPerUnit``, where authored, are returned for
:func:`~mi_pipeline.scene.loaders.load` to apply.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from mi_pipeline.camera import Camera, from_gltf
from mi_pipeline.materials.vocab import part_nouns
from mi_pipeline.optional import require
from mi_pipeline.scene.file_cameras import GLTF_HEIGHT, rigid
from mi_pipeline.scene.mesh import (Scene, SceneError, category_for, merge_parts, object_in_context, own_vertices,
                                    part_label, to_world, unique_name)

USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")


def _world(cache: Any, prim: Any) -> np.ndarray:
    """(4, 4) local-to-world matrix of ``prim`` acting on column vectors (USD's act on row vectors)."""
    return np.asarray(cache.GetLocalToWorldTransform(prim), np.float64).T


def _is_drawn_mesh(prim: Any) -> bool:
    """A mesh prim that renders (its purpose is not ``guide``); visibility is the caller's test."""
    from pxr import UsdGeom

    return prim.IsA(UsdGeom.Mesh) and UsdGeom.Imageable(prim).ComputePurpose() != UsdGeom.Tokens.guide


def _prototype_meshes(root: Any, time: Any) -> list[Any]:
    """The drawn mesh prims at and below a prototype's root prim, left out where a prim from the mesh
    up to the root is invisible (what holds the prototype, e.g. a hidden library scope, does not count)."""
    from pxr import Usd, UsdGeom

    def visible(prim: Any) -> bool:
        while prim and prim != root.GetParent():
            if UsdGeom.Imageable(prim).GetVisibilityAttr().Get(time) == UsdGeom.Tokens.invisible:
                return False
            prim = prim.GetParent()
        return True

    return [prim for prim in Usd.PrimRange(root, Usd.TraverseInstanceProxies())
            if _is_drawn_mesh(prim) and visible(prim)]


def _instanced_meshes(instancer: Any, cache: Any, time: Any) -> list[tuple[Any, np.ndarray]]:
    """(mesh prim, (4, 4) column-vector local-to-world matrix) of every mesh of every active instance
    of a ``UsdGeom.PointInstancer`` at ``time``."""
    from pxr import UsdGeom

    stage = instancer.GetPrim().GetStage()
    protos = [stage.GetPrimAtPath(p) for p in instancer.GetPrototypesRel().GetForwardedTargets()]
    indices = np.asarray(instancer.GetProtoIndicesAttr().Get(time) or [], np.int64)
    if indices.size and (indices.min() < 0 or indices.max() >= len(protos)):
        raise ValueError(f"{instancer.GetPath()}: protoIndices name prototypes it does not have")
    # Per instance: the prototype root's own transform, then the instance's, in the instancer's frame.
    xforms = instancer.ComputeInstanceTransformsAtTime(time, time, UsdGeom.PointInstancer.IncludeProtoXform,
                                                       UsdGeom.PointInstancer.IgnoreMask)
    if len(xforms) != len(indices):
        raise ValueError(f"{instancer.GetPath()}: its positions and protoIndices do not match")
    active = np.asarray(instancer.ComputeMaskAtTime(time) or [True] * len(indices), bool)
    to_world = np.asarray(cache.GetLocalToWorldTransform(instancer.GetPrim()), np.float64)
    below = {k: [(m, np.asarray(cache.ComputeRelativeTransform(m, proto)[0], np.float64))
                 for m in _prototype_meshes(proto, time)] for k, proto in enumerate(protos) if proto}
    # Row-vector matrices compose left to right: mesh in prototype, prototype in instancer, instancer in world.
    return [(mesh, (rel @ np.asarray(xform, np.float64) @ to_world).T)
            for k, xform, on in zip(indices, xforms, active) if on for mesh, rel in below.get(int(k), [])]


def fan(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Triangles fanning (F,) polygons of ``counts`` corners: (T, 3) corner indices into the flat
    face-vertex list, and (T,) the polygon each came from. Polygons of fewer than 3 corners give none."""
    counts = np.asarray(counts, np.int64)
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    n_tri = np.maximum(counts - 2, 0)
    poly = np.repeat(np.arange(len(counts)), n_tri)
    k = np.arange(int(n_tri.sum())) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri)
    s = start[poly]
    return np.stack([s, s + k + 1, s + k + 2], axis=1), poly


def _st(mesh: Any, n_points: int, n_corners: int, time: Any) -> tuple[np.ndarray | None, str]:
    """The mesh's texture coordinates, flattened ((N, 2), v up as USD stores them) and their interpolation
    ('vertex' or 'faceVarying'); (None, '') when it has none the loader can use."""
    from pxr import UsdGeom

    primvar = next((p for p in UsdGeom.PrimvarsAPI(mesh).GetPrimvars()
                    if p.GetTypeName().role == "TextureCoordinate" or p.GetPrimvarName() in ("st", "UVMap")), None)
    if primvar is None or not primvar.HasValue():
        return None, ""
    values = primvar.ComputeFlattened(time)
    if values is None:
        return None, ""
    st = np.asarray(values, np.float64).reshape(-1, 2)
    mode = primvar.GetInterpolation()
    expected = {"vertex": n_points, "varying": n_points, "faceVarying": n_corners}.get(mode)
    if expected is None or len(st) != expected:
        return None, ""
    return st, "faceVarying" if mode == "faceVarying" else "vertex"


def _material_name(binding: Any) -> str | None:
    material = binding.ComputeBoundMaterial()[0]
    return material.GetPrim().GetName() if material else None


def _mesh_pieces(mesh: Any, world: np.ndarray, time: Any
                 ) -> list[tuple[str | None, np.ndarray, np.ndarray, np.ndarray | None]]:
    """(material name, triangles (T, 3), world vertices (V, 3), uv (V, 2) or None) per material subset of
    ``mesh`` at ``time``."""
    from pxr import UsdShade

    points = np.asarray(mesh.GetPointsAttr().Get(time) or [], np.float64).reshape(-1, 3)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get(time) or [], np.int64)
    corners = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(time) or [], np.int64)
    if len(points) == 0 or len(counts) == 0:
        return []
    if counts.sum() != len(corners) or (len(corners) and (corners.min() < 0 or corners.max() >= len(points))):
        raise ValueError(f"{mesh.GetPath()}: face vertex counts and indices do not match its {len(points)} points")
    tri, poly = fan(counts)
    # Left-handed polygons wind the other way round (a mirroring transform too: to_world turns those).
    if mesh.GetOrientationAttr().Get() == "leftHanded":
        tri = tri[:, ::-1]
    st, mode = _st(mesh, len(points), len(corners), time)
    # Face-varying: one vertex per polygon corner, so that a corner's texture coordinate is its own.
    local, faces = (points[corners], tri) if mode == "faceVarying" else (points, corners[tri])
    v, faces, _ = to_world(local, faces, world)
    # USD's t runs up from the image's bottom row; the project's v = 0 is the top row.
    uv = None if st is None else np.column_stack([st[:, 0], 1.0 - st[:, 1]])
    binding = UsdShade.MaterialBindingAPI(mesh.GetPrim())
    subsets = binding.GetMaterialBindSubsets()
    if not subsets:
        return [(_material_name(binding), faces, v, uv)]
    out, covered = [], np.zeros(len(counts), bool)
    for subset in subsets:
        polys = np.zeros(len(counts), bool)
        polys[np.asarray(subset.GetIndicesAttr().Get() or [], np.int64)] = True
        covered |= polys
        out.append((_material_name(UsdShade.MaterialBindingAPI(subset.GetPrim())), polys[poly]))
    if not covered.all():
        out.append((_material_name(binding), ~covered[poly]))
    # Each subset keeps only its own vertices.
    return [(name, *own_vertices(faces[tris], v, uv)) for name, tris in out if tris.any()]


def _camera(cam: Any, world: np.ndarray, name: str, time: Any) -> Camera | None:
    """A perspective ``UsdGeom.Camera`` at ``time`` as a camera (it looks down its local -Z with +Y up, as
    glTF's do)."""
    from pxr import UsdGeom

    if cam.GetProjectionAttr().Get(time) != UsdGeom.Tokens.perspective:
        return None
    focal = float(cam.GetFocalLengthAttr().Get(time))
    h_ap, v_ap = float(cam.GetHorizontalApertureAttr().Get(time)), float(cam.GetVerticalApertureAttr().Get(time))
    if not (focal > 0 and h_ap > 0 and v_ap > 0):
        return None
    width = max(1, int(round(GLTF_HEIGHT * h_ap / v_ap)))
    return from_gltf(rigid(world), 2.0 * math.atan(0.5 * v_ap / focal), width, GLTF_HEIGHT, name)


def object_name(prim: Any) -> str:
    """The name a part takes from a mesh prim: its own where it names a kind of part (RoomPlan's ``Sofa0``
    under ``Sofa_grp``), else its parent's when the parent is a transform holding only this mesh (Blender
    writes ``/root/Sofa/Cube_001``: the object, then its mesh data); either prefixed by the nearest
    ancestor naming a kind of part when it names none (:func:`~mi_pipeline.scene.mesh.object_in_context`)."""
    from pxr import UsdGeom

    own, parent = prim, prim.GetParent()
    if not part_nouns(own.GetName()) and parent and not parent.IsPseudoRoot() and parent.IsA(UsdGeom.Xform) \
            and len(parent.GetChildren()) == 1:
        own = parent
    ancestors = []
    up = own.GetParent()
    while up and not up.IsPseudoRoot():
        ancestors.append(up.GetName())
        up = up.GetParent()
    return object_in_context(own.GetName(), ancestors)


def load_usd(path: Path) -> tuple[Scene, list[Camera], str | None, float | None]:
    """The scene and cameras of a USD stage in its own frame and units, its authored up axis ('y' / 'z' or None)
    and its authored meters per unit (or None)."""
    require("pxr", "usd", "reading USD files")
    from pxr import Tf, Usd, UsdGeom

    try:
        stage = Usd.Stage.Open(str(path))
    except Tf.ErrorException as e:
        raise SceneError(f"{path}: cannot read {path.suffix} file: {str(e).strip().splitlines()[-1]}") from None
    if stage is None:
        raise SceneError(f"{path}: cannot read {path.suffix} file")
    # The earliest time sample, or the default value where nothing is animated.
    time = Usd.TimeCode.EarliestTime()
    cache = UsdGeom.XformCache(time)
    pieces, uvs, cameras = [], [], []
    taken: set[str] = set()
    meshes: list[tuple[Any, np.ndarray]] = []
    walk = iter(Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies()))
    try:
        for prim in walk:
            imageable = UsdGeom.Imageable(prim)
            if not imageable or imageable.ComputeVisibility() == UsdGeom.Tokens.invisible:
                continue
            if prim.IsA(UsdGeom.PointInstancer):
                # Its prototypes are drawn where its instances stand, not where they are authored.
                walk.PruneChildren()
                meshes += _instanced_meshes(UsdGeom.PointInstancer(prim), cache, time)
            elif prim.IsA(UsdGeom.Camera):
                cam = _camera(UsdGeom.Camera(prim), _world(cache, prim), f"{len(cameras):02d}", time)
                cameras += [cam] if cam is not None else []
            elif _is_drawn_mesh(prim):
                meshes.append((prim, _world(cache, prim)))
        for prim, world in meshes:
            for material, f, v, uv in _mesh_pieces(UsdGeom.Mesh(prim), world, time):
                # Instances share their prototype's names: repeats are numbered.
                name = unique_name(part_label(object_name(prim), material, len(meshes) == 1), taken)
                pieces.append((name, category_for(name), v, f, None))
                uvs.append(uv)
    except (ValueError, TypeError) as e:
        raise SceneError(f"{path}: malformed mesh data: {e}") from None
    if not pieces:
        raise SceneError(f"{path}: the stage holds no mesh with faces")
    up = UsdGeom.GetStageUpAxis(stage).lower() if stage.HasAuthoredMetadata("upAxis") else None
    meters = float(UsdGeom.GetStageMetersPerUnit(stage)) if stage.HasAuthoredMetadata("metersPerUnit") else None
    try:
        scene = merge_parts(pieces, name=path.stem, uvs=uvs)
    except SceneError as e:
        raise SceneError(f"{path}: {e}") from None
    return scene, cameras, up, meters
