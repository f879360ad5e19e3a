"""The shipped procedural indoor scenes: bedroom, kitchen, livingroom, bathroom.

Rooms are 4 m x 4 m (x, z in [-2, 2]), 2.6 m high, floor at y = 0, with a back wall
(z = -2), side walls (x = +-2) and an open front and top (the floor runs on past the
front, under the cameras) so that the default first view,
standing at the open side, and environment lighting both reach the inside. Each room is
built from primitives with named parts, includes thin objects (a rug, a picture frame, a
lamp pole, ...), and is deterministic by seed: the seed jitters furniture placement and
sizes by a few centimeters.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from mi_pipeline.camera import look_at
from mi_pipeline.scene import primitives as P
from mi_pipeline.scene.mesh import Scene, merge_parts

ROOM_HALF = 2.0
ROOM_HEIGHT = 2.6
WALL = 0.1
FLOOR_FRONT = 3.5

Piece = tuple[str, str, np.ndarray, np.ndarray, np.ndarray]


class _Builder:
    """Collects named pieces; ``j`` returns a seeded jitter of a few centimeters."""

    def __init__(self, seed: int):
        self.rng = np.random.default_rng(seed)
        self.pieces: list[Piece] = []

    def j(self, scale: float = 0.03) -> float:
        return float(self.rng.uniform(-scale, scale))

    def add(self, name: str, category: str, mesh: P.Mesh) -> None:
        v, f, n = mesh
        self.pieces.append((name, category, v, f, n))

    def shell(self) -> None:
        """Floor and three walls (back, left, right), as boxes whose inner faces face the room."""
        h, r, t = ROOM_HEIGHT, ROOM_HALF, WALL
        # The floor runs on past the open front, under the cameras of the orbit schedule.
        self.add("floor", "floor", P.box((0.0, -t / 2, FLOOR_FRONT / 2 - r / 2), (2 * r + 2 * t, t, r + FLOOR_FRONT)))
        self.add("walls", "wall", P.box((0.0, h / 2, -r - t / 2), (2 * r + 2 * t, h, t)))
        self.add("walls", "wall", P.box((-r - t / 2, h / 2, 0.0), (t, h, 2 * r)))
        self.add("walls", "wall", P.box((r + t / 2, h / 2, 0.0), (t, h, 2 * r)))

    def table(self, name: str, center, size, leg: float = 0.04, rot: float = 0.0) -> None:
        """A table top on four thin legs; ``size`` is (width, height, depth)."""
        cx, cy, cz = center
        w, h, d = size
        top = 0.04
        self.add(name, "furniture", P.box((cx, cy + h - top / 2, cz), (w, top, d), rot))
        legs = []
        for sx in (-1, 1):
            for sz in (-1, 1):
                off = np.array([sx * (w / 2 - leg), 0.0, sz * (d / 2 - leg)])
                off = P._rot_y(rot) @ off
                legs.append(P.box((cx + off[0], cy + (h - top) / 2, cz + off[2]), (leg, h - top, leg), rot))
        self.add(f"{name}_legs", "furniture", P.concat(legs))

    def vase(self, name: str, base, height: float = 0.3, radius: float = 0.08) -> None:
        prof = [(0.0, 0.0), (radius * 0.6, 0.0), (radius, 0.25 * height), (radius * 0.9, 0.6 * height),
                (radius * 0.45, 0.85 * height), (radius * 0.55, height)]
        self.add(name, "object", P.lathe(base, prof, 28))

    def lamp(self, prefix: str, base, height: float, shade_r: float = 0.18) -> None:
        """A floor or table lamp: a foot, a thin pole (1 cm radius) and a conical shade."""
        bx, by, bz = base
        self.add(f"{prefix}_base", "metal_fixture", P.cylinder((bx, by, bz), 0.1, 0.03))
        self.add(f"{prefix}_pole", "metal_fixture", P.cylinder((bx, by + 0.03, bz), 0.01, height - 0.03, 12))
        shade = [(shade_r, 0.0), (shade_r * 0.6, 0.25)]
        self.add(f"{prefix}_shade", "object", P.lathe((bx, by + height - 0.12, bz), shade, 28))

    def scene(self, name: str, cam_origin, cam_target) -> Scene:
        s = merge_parts(self.pieces, name)
        s.first_view = look_at(cam_origin, cam_target, fov_x_deg=65.0, width=512, height=512, name="00")
        s.target = np.asarray(cam_target, float)
        return s


def closure() -> tuple[P.Mesh, P.Mesh]:
    """The front wall and the ceiling slab that close a shell on its open sides (as boxes of
    the shell's thickness, joining its walls at the corners)."""
    h, r, t = ROOM_HEIGHT, ROOM_HALF, WALL
    front = P.box((0.0, h / 2, r + t / 2), (2 * r + 2 * t, h, t))
    ceiling = P.box((0.0, h + t / 2, 0.0), (2 * r + 2 * t, t, 2 * r + 2 * t))
    return front, ceiling


def bedroom(seed: int = 0) -> Scene:
    """A bedroom: bed, pillows, blanket, nightstands, lamp, wardrobe, rug, vase, frame."""
    b = _Builder(seed)
    b.shell()
    bx, bz = b.j(), -0.95 + b.j()
    b.add("bed_frame", "furniture", P.box((bx, 0.2, bz), (1.6, 0.4, 2.0)))
    b.add("bed_headboard", "furniture", P.box((bx, 0.6, -1.93), (1.7, 1.2, 0.08)))
    b.add("mattress", "soft", P.box((bx, 0.5, bz + 0.02), (1.5, 0.2, 1.9)))
    b.add("blanket", "soft", P.box((bx, 0.615, bz + 0.35), (1.56, 0.03, 1.2)))
    b.add("pillows", "soft", P.concat([P.box((bx + sx * 0.38, 0.67, -1.7), (0.6, 0.14, 0.35)) for sx in (-1, 1)]))
    for side, sx in (("left", -1), ("right", 1)):
        b.add(f"nightstand_{side}", "furniture", P.box((bx + sx * 1.1, 0.275, -1.7), (0.45, 0.55, 0.4)))
    b.lamp("lamp", (bx - 1.1, 0.55, -1.75), 0.5)
    b.vase("vase", (bx + 1.12, 0.55, -1.68), 0.28, 0.07)
    b.add("wardrobe", "furniture", P.box((1.68 + b.j(0.01), 1.0, 0.6), (0.6, 2.0, 1.2)))
    b.add("wardrobe_handles", "metal_fixture", P.concat([P.cylinder((1.37, 0.9, 0.6 + dz), 0.012, 0.3, 10) for dz in (-0.05, 0.05)]))
    b.add("rug", "soft", P.box((bx + b.j(), 0.005, 0.55), (2.0, 0.01, 1.3)))
    b.add("picture_frame", "object", P.box((-1.98, 1.5, -0.6), (0.02, 0.6, 0.9)))
    return b.scene("bedroom", (0.2, 2.0, 2.4), (0.0, 0.5, -0.8))


def kitchen(seed: int = 0) -> Scene:
    """A kitchen: counters, countertop, upper cabinets, fridge, oven, table, chairs, bowl, faucet."""
    b = _Builder(seed)
    b.shell()
    b.add("lower_cabinets", "furniture", P.box((-0.3, 0.43, -1.7), (2.8, 0.86, 0.6)))
    b.add("countertop", "furniture", P.box((-0.3, 0.88, -1.68), (2.84, 0.04, 0.64)))
    b.add("upper_cabinets", "furniture", P.box((-0.3, 1.85, -1.82), (2.8, 0.7, 0.35)))
    b.add("cabinet_handles", "metal_fixture", P.concat([P.box((-1.4 + 0.7 * i, 0.72, -1.39), (0.2, 0.015, 0.02)) for i in range(5)]))
    b.add("fridge", "appliance", P.box((1.55, 0.95, -1.65), (0.8, 1.9, 0.7)))
    b.add("oven_door", "appliance", P.box((0.4, 0.45, -1.395), (0.6, 0.6, 0.01)))
    b.add("faucet", "metal_fixture", P.concat([P.cylinder((-0.9, 0.9, -1.8), 0.015, 0.3, 12), P.box((-0.9, 1.19, -1.7), (0.03, 0.03, 0.2))]))
    tx, tz = b.j(), 0.35 + b.j()
    b.table("table", (tx, 0.0, tz), (1.2, 0.76, 0.8))
    for i, (dx, dz) in enumerate(((-0.35, -0.6), (0.35, -0.6), (-0.35, 0.6), (0.35, 0.6))):
        cx, cz = tx + dx, tz + dz
        b.add("chairs", "furniture", P.box((cx, 0.45, cz), (0.42, 0.04, 0.42)))
        b.add("chairs", "furniture", P.box((cx, 0.72, cz + np.sign(dz) * 0.19), (0.42, 0.5, 0.03)))
        for lx in (-0.18, 0.18):
            for lz in (-0.18, 0.18):
                b.add("chair_legs", "furniture", P.box((cx + lx, 0.215, cz + lz), (0.03, 0.43, 0.03)))
    bowl = [(0.0, 0.0), (0.06, 0.0), (0.12, 0.05), (0.15, 0.1)]
    b.add("bowl", "object", P.lathe((tx + 0.2, 0.76, tz), bowl, 28))
    b.vase("vase", (tx - 0.3, 0.76, tz - 0.1), 0.25, 0.06)
    return b.scene("kitchen", (0.3, 2.1, 2.5), (0.0, 0.65, -0.7))


def livingroom(seed: int = 0) -> Scene:
    """A living room: sofa, cushions, coffee table, TV stand and TV, bookshelf, floor lamp, rug."""
    b = _Builder(seed)
    b.shell()
    sx, sz = b.j(), -1.45 + b.j()
    b.add("sofa", "soft", P.concat([
        P.box((sx, 0.22, sz), (2.0, 0.44, 0.9)),
        P.box((sx, 0.62, sz - 0.36), (2.0, 0.5, 0.18)),
        P.box((sx - 0.92, 0.55, sz), (0.16, 0.3, 0.9)),
        P.box((sx + 0.92, 0.55, sz), (0.16, 0.3, 0.9)),
    ]))
    b.add("cushions", "soft", P.concat([P.box((sx + dx, 0.5, sz + 0.05), (0.8, 0.12, 0.7)) for dx in (-0.42, 0.42)]))
    b.table("coffee_table", (sx + b.j(), 0.0, -0.3), (1.1, 0.42, 0.6), leg=0.03)
    b.add("tv_stand", "furniture", P.box((-1.72, 0.25, 0.4), (0.5, 0.5, 1.6)))
    b.add("tv", "appliance", P.box((-1.75, 0.95, 0.4), (0.05, 0.65, 1.15)))
    shelf = [P.box((1.95 - 0.15, 1.0, 0.8 + dz), (0.3, 2.0, 0.02)) for dz in (-0.45, 0.45)]
    shelf += [P.box((1.8, 0.02 + 0.48 * i, 0.8), (0.3, 0.02, 0.9)) for i in range(5)]
    b.add("bookshelf", "furniture", P.concat(shelf))
    books = [P.box((1.8, 0.02 + 0.48 * i + 0.13, 0.5 + 0.09 * k), (0.2, 0.22 + 0.03 * (k % 3), 0.05)) for i in range(1, 4) for k in range(5)]
    b.add("books", "object", P.concat(books))
    b.lamp("floor_lamp", (1.3, 0.0, -1.6), 1.6, 0.22)
    b.add("rug", "soft", P.box((sx, 0.005, -0.3), (2.4, 0.01, 1.6)))
    b.vase("vase", (sx + 0.25 + b.j(), 0.42, -0.3), 0.3, 0.07)
    b.add("picture_frame", "object", P.box((sx, 1.6, -1.98), (1.0, 0.7, 0.02)))
    return b.scene("livingroom", (0.0, 2.0, 2.5), (0.0, 0.5, -0.7))


def bathroom(seed: int = 0) -> Scene:
    """A bathroom: bathtub, sink cabinet and basin, mirror, toilet, towel rail and towel, bath mat."""
    b = _Builder(seed)
    b.shell()
    tx = -1.2 + b.j()
    tub = [P.box((tx, 0.04, -1.2), (0.8, 0.08, 1.6)), P.box((tx - 0.37, 0.3, -1.2), (0.06, 0.6, 1.6)),
           P.box((tx + 0.37, 0.3, -1.2), (0.06, 0.6, 1.6)), P.box((tx, 0.3, -1.97), (0.8, 0.6, 0.06)),
           P.box((tx, 0.3, -0.43), (0.8, 0.6, 0.06))]
    b.add("bathtub", "sanitary", P.concat(tub))
    b.add("tub_faucet", "metal_fixture", P.concat([P.cylinder((tx, 0.6, -1.9), 0.015, 0.2, 12), P.box((tx, 0.8, -1.84), (0.03, 0.03, 0.14))]))
    cx = 0.5 + b.j()
    b.add("sink_cabinet", "furniture", P.box((cx, 0.4, -1.72), (0.9, 0.8, 0.55)))
    basin = [(0.0, 0.0), (0.1, 0.0), (0.2, 0.08), (0.24, 0.15)]
    b.add("basin", "sanitary", P.lathe((cx, 0.8, -1.7), basin, 32))
    b.add("sink_faucet", "metal_fixture", P.concat([P.cylinder((cx, 0.8, -1.93), 0.012, 0.25, 12), P.box((cx, 1.04, -1.87), (0.025, 0.025, 0.12))]))
    b.add("mirror", "object", P.box((cx, 1.6, -1.985), (0.8, 0.8, 0.01)))
    toilet = [P.box((1.45, 0.2, -0.9), (0.4, 0.4, 0.55)), P.cylinder((1.45, 0.4, -0.85), 0.22, 0.05, 24),
              P.box((1.45, 0.65, -1.17), (0.42, 0.5, 0.16))]
    b.add("toilet", "sanitary", P.concat(toilet))
    b.add("towel_rail", "metal_fixture", P.box((1.93, 1.1, 0.2), (0.025, 0.025, 0.7)))
    b.add("towel", "soft", P.box((1.9, 0.85, 0.2), (0.04, 0.5, 0.5)))
    b.add("bath_mat", "soft", P.box((tx + 0.7, 0.006, -0.5), (0.5, 0.012, 0.8)))
    return b.scene("bathroom", (0.1, 2.0, 2.4), (0.0, 0.55, -0.9))


SCENES: dict[str, Callable[[int], Scene]] = {
    "bedroom": bedroom,
    "kitchen": kitchen,
    "livingroom": livingroom,
    "bathroom": bathroom,
}
