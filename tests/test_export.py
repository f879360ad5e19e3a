"""Export tests: each file is read back by an independent reader (trimesh, pygltflib, PIL, Mitsuba)."""

from __future__ import annotations

import io
import struct
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from mi_pipeline.export import write_glb, write_mitsuba_xml, write_obj, write_ply, write_texture_pngs
from mi_pipeline.io.images import linear_to_srgb

S = 8


def quad() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit quad in the z = 0 plane facing +z; uv (x, 1 - y) so the top edge (y = 1) has v = 0."""
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
    f = np.array([[0, 1, 2], [0, 2, 3]], np.int32)
    uv = np.stack([v[:, 0], 1.0 - v[:, 1]], axis=1).astype(np.float32)
    return v, f, uv


def atlas() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Linear 0.5 gray basecolor, roughness 0.25, metallic 1 on the left half of the image."""
    b = np.full((S, S, 3), 0.5, np.float32)
    r = np.full((S, S), 0.25, np.float32)
    m = np.zeros((S, S), np.float32)
    m[:, : S // 2] = 1.0
    return b, r, m


SRGB_HALF = int(np.rint(linear_to_srgb(np.float32(0.5)) * 255))  # 188


class TestGlb:
    @pytest.fixture
    def glb(self, tmp_path: Path) -> Path:
        path = tmp_path / "scene.glb"
        cam = np.eye(4)
        cam[:3, 3] = [0.5, 0.5, 2.0]
        write_glb(path, *quad(), *atlas(), cameras=[("cam0", cam, 0.8, 1.5)])
        return path

    def test_container_layout(self, glb: Path) -> None:
        data = glb.read_bytes()
        magic, version, total = struct.unpack_from("<III", data, 0)
        assert (magic, version, total) == (0x46546C67, 2, len(data))
        json_len, json_type = struct.unpack_from("<II", data, 12)
        bin_len, bin_type = struct.unpack_from("<II", data, 20 + json_len)
        assert json_type == 0x4E4F534A and bin_type == 0x004E4942
        assert json_len % 4 == 0 and bin_len % 4 == 0
        assert 28 + json_len + bin_len == len(data)

    def test_trimesh(self, glb: Path) -> None:
        import trimesh

        scene = trimesh.load(glb)
        assert len(scene.geometry) == 1
        mesh = next(iter(scene.geometry.values()))
        assert len(mesh.vertices) == 4 and len(mesh.faces) == 2
        assert isinstance(mesh.visual.material, trimesh.visual.material.PBRMaterial)
        # trimesh stores uv with v up, so it must hold 1 - v of what we wrote.
        _, _, uv = quad()
        order = [int(np.argmin(np.linalg.norm(quad()[0] - p, axis=1))) for p in mesh.vertices]
        np.testing.assert_allclose(mesh.visual.uv, np.stack([uv[order, 0], 1 - uv[order, 1]], 1), atol=1e-6)
        img = np.asarray(mesh.visual.material.baseColorTexture.convert("RGB"))
        assert img.shape == (S, S, 3) and np.all(img == SRGB_HALF)

    def test_pygltflib(self, glb: Path) -> None:
        import pygltflib

        gltf = pygltflib.GLTF2().load(str(glb))
        prim = gltf.meshes[0].primitives[0]
        assert gltf.accessors[prim.attributes.POSITION].count == 4
        assert gltf.accessors[prim.attributes.NORMAL].count == 4
        assert gltf.accessors[prim.attributes.TEXCOORD_0].count == 4
        assert gltf.accessors[prim.indices].count == 6
        assert gltf.accessors[prim.indices].componentType == pygltflib.UNSIGNED_INT
        np.testing.assert_allclose(gltf.accessors[prim.attributes.POSITION].min, [0, 0, 0])
        np.testing.assert_allclose(gltf.accessors[prim.attributes.POSITION].max, [1, 1, 0])
        pbr = gltf.materials[prim.material].pbrMetallicRoughness
        assert pbr.metallicFactor == 1.0 and pbr.roughnessFactor == 1.0
        blob = gltf.binary_blob()

        def image(tex_index: int) -> np.ndarray:
            im = gltf.images[gltf.textures[tex_index].source]
            assert im.mimeType == "image/png"
            view = gltf.bufferViews[im.bufferView]
            return np.asarray(Image.open(io.BytesIO(blob[view.byteOffset : view.byteOffset + view.byteLength])))

        assert np.all(image(pbr.baseColorTexture.index) == SRGB_HALF)
        mr = image(pbr.metallicRoughnessTexture.index)
        assert np.all(mr[..., 1] == 64)  # roughness 0.25
        assert np.all(mr[:, : S // 2, 2] == 255) and np.all(mr[:, S // 2 :, 2] == 0)
        # Index data and positions read straight from the buffer.
        acc = gltf.accessors[prim.indices]
        view = gltf.bufferViews[acc.bufferView]
        idx = np.frombuffer(blob, "<u4", count=acc.count, offset=view.byteOffset + (acc.byteOffset or 0))
        np.testing.assert_array_equal(idx.reshape(-1, 3), quad()[1])
        acc = gltf.accessors[prim.attributes.NORMAL]
        view = gltf.bufferViews[acc.bufferView]
        nrm = np.frombuffer(blob, "<f4", count=3 * acc.count, offset=view.byteOffset).reshape(-1, 3)
        np.testing.assert_allclose(nrm, [[0, 0, 1]] * 4, atol=1e-6)
        for v in gltf.bufferViews:
            assert v.byteOffset % 4 == 0

    def test_cameras(self, glb: Path) -> None:
        import pygltflib

        gltf = pygltflib.GLTF2().load(str(glb))
        assert len(gltf.cameras) == 1 and gltf.cameras[0].type == "perspective"
        assert gltf.cameras[0].perspective.yfov == pytest.approx(0.8)
        assert gltf.cameras[0].perspective.aspectRatio == pytest.approx(1.5)
        node = next(n for n in gltf.nodes if n.camera == 0)
        # Column-major: the translation is in the last four values.
        np.testing.assert_allclose(node.matrix[12:15], [0.5, 0.5, 2.0])
        assert gltf.nodes.index(node) in gltf.scenes[0].nodes

    def test_bad_shapes(self, tmp_path: Path) -> None:
        v, f, uv = quad()
        b, r, m = atlas()
        with pytest.raises(ValueError, match="uv"):
            write_glb(tmp_path / "x.glb", v, f, uv[:3], b, r, m)
        with pytest.raises(ValueError, match="roughness"):
            write_glb(tmp_path / "x.glb", v, f, uv, b, r[:4], m)


class TestObj:
    def test_roundtrip(self, tmp_path: Path) -> None:
        import trimesh

        v, f, uv = quad()
        path = tmp_path / "scene.obj"
        write_obj(path, v, f, uv, *atlas())
        for name in ("scene.mtl", "basecolor.png", "roughness.png", "metallic.png"):
            assert (tmp_path / name).is_file()
        mtl = (tmp_path / "scene.mtl").read_text().split()
        for key in ("map_Kd", "map_Pr", "map_Pm", "Pr", "Pm"):
            assert key in mtl
        mesh = trimesh.load(path, force="mesh", process=False)
        assert len(mesh.vertices) == 4 and len(mesh.faces) == 2
        order = [int(np.argmin(np.linalg.norm(v - p, axis=1))) for p in mesh.vertices]
        # OBJ vt is v-up: undoing the flip recovers the glTF-convention uv.
        recovered = np.stack([mesh.visual.uv[:, 0], 1.0 - mesh.visual.uv[:, 1]], axis=1)
        np.testing.assert_allclose(recovered, uv[order], atol=1e-6)
        img = np.asarray(mesh.visual.material.image.convert("RGB"))
        assert np.all(img == SRGB_HALF)
        assert np.all(np.asarray(Image.open(tmp_path / "roughness.png")) == 64)


@pytest.fixture
def mi():
    from mi_pipeline import backend

    try:
        return backend.mitsuba()
    except backend.BackendError as e:
        pytest.skip(str(e))


def write_mitsuba_quad(mi, folder: Path, basecolor: np.ndarray) -> Path:
    """Quad, textures, PLY and an XML whose 16x16 sensor sees only the quad (fov 20 deg at 2 m)."""
    v, f, uv = quad()
    write_ply(folder / "mesh.ply", v, f, uv)
    b, r, m = atlas()
    write_texture_pngs(folder, basecolor, np.ones_like(r), np.zeros_like(m))
    to_world = np.array(mi.ScalarTransform4f.look_at(origin=[0.5, 0.5, 2.0], target=[0.5, 0.5, 0.0], up=[0, 1, 0]).matrix)
    path = folder / "scene.xml"
    write_mitsuba_xml(path, "mesh.ply", "basecolor.png", "roughness.png", "metallic.png",
                      to_world=to_world, fov_x_deg=20.0, width=16, height=16, spp=4)
    return path


class TestMitsubaXml:
    def test_ply_reads_back(self, mi, tmp_path: Path) -> None:
        v, f, uv = quad()
        write_ply(tmp_path / "mesh.ply", v, f, uv)
        params = mi.traverse(mi.load_dict({"type": "ply", "filename": str(tmp_path / "mesh.ply")}))
        np.testing.assert_allclose(np.array(params["vertex_positions"]).reshape(-1, 3), v)
        np.testing.assert_allclose(np.array(params["vertex_texcoords"]).reshape(-1, 2), uv)
        np.testing.assert_array_equal(np.array(params["faces"]).reshape(-1, 3), f)
        np.testing.assert_allclose(np.array(params["vertex_normals"]).reshape(-1, 3), [[0, 0, 1]] * 4, atol=1e-6)

    def test_renders_red(self, mi, tmp_path: Path) -> None:
        b = np.zeros((S, S, 3), np.float32)
        b[..., 0] = 0.8
        scene = mi.load_file(str(write_mitsuba_quad(mi, tmp_path, b)))
        img = np.array(mi.render(scene, seed=0))
        assert img.shape == (16, 16, 3) and np.all(np.isfinite(img))
        mean = img.mean(axis=(0, 1))
        assert mean[0] > 0.3 and mean[0] > 5 * mean[1] and mean[0] > 5 * mean[2]

    def test_v_convention(self, mi, tmp_path: Path) -> None:
        # Top image half red, bottom half blue: the rendered top (world +y, v = 0) must be red.
        b = np.zeros((S, S, 3), np.float32)
        b[: S // 2, :, 0] = 0.8
        b[S // 2 :, :, 2] = 0.8
        img = np.array(mi.render(mi.load_file(str(write_mitsuba_quad(mi, tmp_path, b))), seed=0))
        top, bottom = img[:6].mean(axis=(0, 1)), img[-6:].mean(axis=(0, 1))
        assert top[0] > 5 * top[2] and bottom[2] > 5 * bottom[0]
