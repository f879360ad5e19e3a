"""Mitsuba 3 scene export: a binary PLY mesh and a scene XML with a textured principled BSDF.

Mitsuba's PLY loader keeps texture coordinates as stored, and its bitmap lookup takes
v = 0 as the top image row (the project's glTF convention), so uv is written unchanged
(only its OBJ loader flips v). Checked by tests/test_export.py.
"""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np



def constant_emitter_xml(radiance: float = 1.0) -> str:
    """XML of a uniform environment emitter of the given radiance."""
    return f'    <emitter type="constant">\n        <rgb name="radiance" value="{radiance:g}"/>\n    </emitter>\n'


def envmap_emitter_xml(filename: str, scale: float = 1.0) -> str:
    """XML of an environment map emitter (lat-long EXR/HDR path, relative to the XML or absolute)."""
    return (
        f'    <emitter type="envmap">\n        <string name="filename" value={quoteattr(filename)}/>\n'
        f'        <float name="scale" value="{scale:g}"/>\n    </emitter>\n'
    )


def emitters_xml(description: list[dict]) -> str:
    """XML of the emitters of a :func:`mi_pipeline.render.lighting.describe` description
    (environment files are referred to by their names, relative to the XML)."""

    def rgb(name: str, v: list[float]) -> str:
        return f'        <rgb name="{name}" value="{" ".join(f"{x:.9g}" for x in v)}"/>\n'

    parts = []
    for d in description:
        if d["type"] == "rectangle_area":
            values = " ".join(f"{x:.9g}" for x in np.ravel(d["to_world"]))
            parts.append('    <shape type="rectangle">\n'
                         f'        <transform name="to_world">\n            <matrix value="{values}"/>\n        </transform>\n'
                         '        <emitter type="area">\n    ' + rgb("radiance", d["radiance"]) + "        </emitter>\n"
                         "    </shape>\n")
        elif d["type"] == "point":
            x, y, z = d["position"]
            parts.append('    <emitter type="point">\n'
                         f'        <point name="position" x="{x:.9g}" y="{y:.9g}" z="{z:.9g}"/>\n'
                         + rgb("intensity", d["intensity"]) + "    </emitter>\n")
        elif d["type"] == "envmap":
            parts.append(envmap_emitter_xml(d["file"], d["scale"]))
        else:
            raise ValueError(f"unknown emitter type '{d['type']}' in a lighting description")
    return "".join(parts)


def _bitmap_xml(name: str, filename: str, raw: bool) -> str:
    return (
        f'            <texture type="bitmap" name="{name}">\n'
        f"                <string name=\"filename\" value={quoteattr(filename)}/>\n"
        f'                <boolean name="raw" value="{"true" if raw else "false"}"/>\n'
        '                <string name="filter_type" value="bilinear"/>\n'
        '                <string name="wrap_mode" value="clamp"/>\n'
        "            </texture>\n"
    )


def _sensor_xml(to_world: np.ndarray, fov_x_deg: float, width: int, height: int, spp: int) -> str:
    mat = np.asarray(to_world, dtype=np.float64)
    if mat.shape != (4, 4):
        raise ValueError(f"to_world must be (4, 4), got {mat.shape}")
    # Mitsuba's <matrix> takes the 16 values row-major.
    values = " ".join(f"{x:.9g}" for x in mat.ravel())
    return (
        '    <sensor type="perspective">\n'
        '        <string name="fov_axis" value="x"/>\n'
        f'        <float name="fov" value="{fov_x_deg:.9g}"/>\n'
        f'        <transform name="to_world">\n            <matrix value="{values}"/>\n        </transform>\n'
        f'        <sampler type="independent">\n            <integer name="sample_count" value="{spp}"/>\n        </sampler>\n'
        '        <film type="hdrfilm">\n'
        f'            <integer name="width" value="{width}"/>\n            <integer name="height" value="{height}"/>\n'
        '            <rfilter type="box"/>\n'
        "        </film>\n"
        "    </sensor>\n"
    )


def write_mitsuba_xml(
    path: str | Path,
    mesh_filename: str,
    basecolor_png: str,
    roughness_png: str,
    metallic_png: str,
    emitters_xml: str | None = None,
    to_world: np.ndarray | None = None,
    fov_x_deg: float = 60.0,
    width: int = 512,
    height: int = 512,
    spp: int = 64,
    max_depth: int = 6,
) -> None:
    """Write a Mitsuba 3 scene (version 3.0.0) with a PLY mesh and a textured principled BSDF.

    File names are written as given (relative ones resolve against the XML's folder).
    basecolor_png is sRGB-encoded (raw=false); roughness_png (perceptual) and metallic_png
    are linear (raw=true). The BSDF is two-sided. ``emitters_xml`` is inserted as is; None
    gives a constant emitter of radiance 1, "" gives no emitter. With ``to_world`` (4, 4)
    (Mitsuba camera-to-world, columns left, up, forward, origin) a perspective sensor of
    horizontal fov ``fov_x_deg`` and ``width`` x ``height`` pixels is added; without it the
    scene has no sensor and one must be passed to ``mi.render``.
    """
    emitters = constant_emitter_xml() if emitters_xml is None else emitters_xml
    sensor = "" if to_world is None else _sensor_xml(to_world, fov_x_deg, width, height, spp)
    xml = (
        '<scene version="3.0.0">\n'
        f'    <integrator type="path">\n        <integer name="max_depth" value="{max_depth}"/>\n    </integrator>\n'
        f"{sensor}"
        '    <shape type="ply" id="scene">\n'
        f"        <string name=\"filename\" value={quoteattr(mesh_filename)}/>\n"
        '        <bsdf type="twosided">\n'
        '            <bsdf type="principled">\n'
        + _bitmap_xml("base_color", basecolor_png, raw=False)
        + _bitmap_xml("roughness", roughness_png, raw=True)
        + _bitmap_xml("metallic", metallic_png, raw=True)
        + "            </bsdf>\n"
        "        </bsdf>\n"
        "    </shape>\n"
        f"{emitters}"
        "</scene>\n"
    )
    Path(path).write_text(xml)
