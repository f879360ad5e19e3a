"""Procedural pattern kernels behind the material library.

Every pattern maps points `p` (N, 3) in pattern units (world meters divided by the
material's pattern scale) and unit normals `n` (N, 3) to two fields in [0, 1]:
`t`, a position along the material's colour palette, and `r`, a position in its roughness
range. Patterns that need a surface frame (boards, tiles, weaves, brushing) project onto
the plane picked by the normal's dominant axis, so no UVs are needed.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from . import noise

Fields = tuple[np.ndarray, np.ndarray]
Pattern = Callable[[np.ndarray, np.ndarray, int, dict], Fields]


def _smoothstep(a: float, b: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((x - a) / (b - a), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _unit(x: np.ndarray) -> np.ndarray:
    return np.clip(x, 0.0, 1.0).astype(np.float32)


def planar(p: np.ndarray, n: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """In-plane coordinates (u, v) and the off-plane coordinate w, each (N,), for the plane
    perpendicular to each normal's dominant axis (X -> (z, y), Y -> (x, z), Z -> (x, y))."""
    axis = np.argmax(np.abs(n), axis=1)
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    u = np.where(axis == 0, z, x)
    v = np.where(axis == 1, z, y)
    w = np.choose(axis, (x, y, z))
    return u, v, w


def wood(p: np.ndarray, n: np.ndarray, seed: int, opt: dict) -> Fields:
    """Growth rings around an axis parallel to X, one ring per pattern unit."""
    y, z = p[:, 1], p[:, 2]
    # Low-frequency warp of the ring radius (knots, uneven growth), stretched along the grain.
    warp = noise.fbm(p * np.float32([0.02, 0.15, 0.15]), octaves=3, seed=seed)
    radius = np.sqrt((y + 60.0) ** 2 + (z + 45.0) ** 2) + opt.get("warp", 6.0) * warp
    ring = radius - np.floor(radius)
    late = _smoothstep(0.7, 0.95, ring)
    # Fine pores/streaks: noise elongated along the grain.
    streak = noise.value_noise(p * np.float32([0.08, 6.0, 6.0]), seed + 1)
    tone = noise.fbm(p * np.float32([0.01, 0.05, 0.05]), octaves=2, seed=seed + 2)
    t = 0.72 - opt.get("contrast", 0.45) * late + 0.1 * streak + 0.35 * tone
    return _unit(t), _unit(0.35 + 0.4 * late + 0.25 * streak)


def _board_wood(lu: np.ndarray, lv: np.ndarray, w: np.ndarray, board: np.ndarray, seed: int,
                opt: dict) -> np.ndarray:
    """Wood tone for board-local coordinates (grain along lu), decorrelated per board."""
    rings = opt.get("rings", 12.0)
    off = np.stack([board * 37.0, board * 53.0, board * 71.0], axis=1) * 100.0
    local = np.stack([lu, lv, w], axis=1) * np.float32(rings) + off.astype(np.float32)
    t, _ = wood(local, np.zeros_like(local), seed, opt)
    return t


def planks(p: np.ndarray, n: np.ndarray, seed: int, opt: dict) -> Fields:
    """Floorboards one unit wide and `length` units long in staggered rows, with seams.
    Palette: seam, dark, mid, light."""
    u, v, w = planar(p, n)
    length, seam = opt.get("length", 7.0), opt.get("seam", 0.025)
    row = np.floor(v)
    zero = np.zeros_like(row)
    stagger = noise.cell_random(np.stack([row, zero, zero], axis=1), seed + 11) * length
    us = u + stagger
    col = np.floor(us / length)
    lu, lv = us - col * length, v - row
    board = noise.cell_random(np.stack([col, row, zero], axis=1), seed + 12)
    edge = np.minimum(np.minimum(lv, 1.0 - lv), np.minimum(lu, length - lu) * 0.5)
    t_wood = _board_wood(lu, lv, w, board, seed, opt)
    t = np.where(edge < seam, 0.0, 1.0 / 3.0 + (2.0 / 3.0) * (0.7 * t_wood + 0.3 * board))
    r = np.where(edge < seam, 1.0, 0.3 + 0.5 * board)
    return _unit(t), _unit(r)


def parquet(p: np.ndarray, n: np.ndarray, seed: int, opt: dict) -> Fields:
    """Basket-weave parquet: unit blocks of `slats` slats, alternating direction per block.
    Palette: seam, dark, mid, light."""
    u, v, w = planar(p, n)
    k, seam = opt.get("slats", 4.0), opt.get("seam", 0.02)
    bi, bj = np.floor(u), np.floor(v)
    fu, fv = u - bi, v - bj
    across = ((bi + bj) % 2) == 0
    # Slat index and along/across coordinates depend on the block's direction.
    along = np.where(across, fu, fv)
    side = np.where(across, fv, fu) * k
    slat = np.floor(side)
    board = noise.cell_random(np.stack([bi, bj, slat], axis=1), seed + 13)
    ls = side - slat
    edge = np.minimum(np.minimum(ls, 1.0 - ls) / k, np.minimum(along, 1.0 - along))
    t_wood = _board_wood(along * k, ls, w, board, seed, opt)
    t = np.where(edge < seam, 0.0, 1.0 / 3.0 + (2.0 / 3.0) * (0.65 * t_wood + 0.35 * board))
    r = np.where(edge < seam, 1.0, 0.3 + 0.4 * board)
    return _unit(t), _unit(r)


def marble(p: np.ndarray, n: np.ndarray, seed: int, opt: dict) -> Fields:
    """Turbulent sine veins (Perlin marble). Palette: base, cloud, vein."""
    turb = noise.turbulence(p, octaves=6, seed=seed)
    phase = (p[:, 0] + 0.6 * p[:, 1] + 0.35 * p[:, 2]) * 2.0 + opt.get("turb", 7.0) * turb
    vein = (1.0 - np.abs(np.sin(phase))) ** opt.get("sharp", 10.0)
    cloud = 0.5 + 0.5 * noise.fbm(p * 2.5, octaves=4, seed=seed + 1)
    t = np.maximum(0.5 * cloud, vein)
    return _unit(t), _unit(0.3 * cloud + 0.7 * vein)


def granite(p: np.ndarray, n: np.ndarray, seed: int, opt: dict) -> Fields:
    """Crystal speckles: each Worley cell takes one palette entry; mottled overall tone."""
    _, _, cid = noise.worley(p, seed)
    pick = (cid >> np.uint32(8)).astype(np.float32) / float(1 << 24)
    k = opt.get("ncolors", 4.0)
    # Skewed pick: the first palette entries (the matrix) dominate, the last ones are rarer.
    t = np.floor(pick ** 1.6 * k) / (k - 1.0)
    mottle = noise.fbm(p * 0.08, octaves=3, seed=seed + 1)
    return _unit(t + 0.15 * mottle), _unit(0.5 + 0.5 * mottle + 0.3 * (pick - 0.5))


def slate(p: np.ndarray, n: np.ndarray, seed: int, opt: dict) -> Fields:
    """Layered cleft stone: noise compressed across the bedding plane (Y)."""
    layers = noise.fbm(p * np.float32([1.0, 6.0, 1.0]), octaves=5, seed=seed)
    patches = noise.fbm(p * 0.3, octaves=3, seed=seed + 1)
    t = 0.5 + 0.9 * layers + 0.5 * patches
    return _unit(t), _unit(0.5 + 1.2 * layers)


def tiles(p: np.ndarray, n: np.ndarray, seed: int, opt: dict) -> Fields:
    """A grid of unit-wide, `aspect`-tall tiles with grout lines, rows shifted by `offset`.

    Per-tile colour: `checker` alternates palette ends, `pick` draws a random palette
    entry, otherwise a random blend of the two tile colours by `vary`. Palette: grout,
    tile colours...
    """
    u, v, w = planar(p, n)
    aspect, grout = opt.get("aspect", 1.0), opt.get("grout", 0.03)
    k = opt.get("ncolors", 3.0)
    vs = v / aspect
    row = np.floor(vs)
    us = u + opt.get("offset", 0.0) * row
    col = np.floor(us)
    fu, fv = us - col, vs - row
    edge = np.minimum(np.minimum(fu, 1.0 - fu), np.minimum(fv, 1.0 - fv) * aspect)
    rnd = noise.cell_random(np.stack([col, row, np.zeros_like(row)], axis=1), seed + 21)
    first = 1.0 / (k - 1.0)
    if opt.get("checker", 0.0):
        t_tile = np.where((col + row) % 2 == 0, first, 1.0)
    elif opt.get("pick", 0.0):
        t_tile = (1.0 + np.floor(rnd * (k - 1.0))) / (k - 1.0)
    else:
        t_tile = first + (1.0 - first) * rnd * opt.get("vary", 0.3)
    surface = noise.fbm(p * opt.get("grain", 4.0), octaves=3, seed=seed + 22)
    t_tile = t_tile + opt.get("surface", 0.04) * surface
    is_grout = edge < grout
    t = np.where(is_grout, 0.0, np.clip(t_tile, first, 1.0))
    r = np.where(is_grout, 1.0, 0.25 * rnd + 0.5 * np.abs(surface))
    return _unit(t), _unit(r)


def weave(p: np.ndarray, n: np.ndarray, seed: int, opt: dict) -> Fields:
    """Plain weave, one thread per unit, with slubs and large-scale tonal drift."""
    u, v, w = planar(p, n)
    iu, iv = np.floor(u), np.floor(v)
    fu, fv = u - iu, v - iv
    warp_on_top = ((iu + iv) % 2) == 0
    # Thread cross-section: bright on the crown, dark where the other thread dives under.
    crown = np.where(warp_on_top, np.sin(np.pi * fu), np.sin(np.pi * fv))
    slub = noise.value_noise(np.stack([iu * 0.7, v * 0.05, w], axis=1), seed)
    drift = noise.fbm(p * opt.get("drift", 0.03), octaves=3, seed=seed + 1)
    t = 0.45 + 0.25 * crown + 0.15 * slub + 0.6 * drift
    return _unit(t), _unit(0.4 + 0.6 * (1.0 - crown))


def pile(p: np.ndarray, n: np.ndarray, seed: int, opt: dict) -> Fields:
    """Pile fabrics and carpet: Worley tufts at one unit plus crushed/trodden patches."""
    f1, _, cid = noise.worley(p, seed)
    tuft = np.clip(1.0 - f1, 0.0, 1.0)
    jitter = (cid >> np.uint32(8)).astype(np.float32) / float(1 << 24)
    patch = noise.fbm(p * opt.get("patch", 0.04), octaves=4, seed=seed + 1)
    t = 0.5 + opt.get("tuft", 0.35) * (tuft - 0.5) + 0.15 * (jitter - 0.5) + opt.get("amp", 0.9) * patch
    return _unit(t), _unit(0.5 + 0.5 * (tuft - 0.5) + patch)


def concrete(p: np.ndarray, n: np.ndarray, seed: int, opt: dict) -> Fields:
    """Cement mottling, aggregate grain and dark air pores."""
    mottle = noise.fbm(p, octaves=6, seed=seed)
    f1, _, _ = noise.worley(p * 25.0, seed + 1)
    pores = 1.0 - _smoothstep(0.05, 0.2, f1)
    grain = noise.value_noise(p * 60.0, seed + 2)
    t = 0.55 + 0.9 * mottle + 0.06 * grain - opt.get("pores", 0.6) * pores
    return _unit(t), _unit(0.5 + 0.8 * mottle + 0.5 * pores)


def plaster(p: np.ndarray, n: np.ndarray, seed: int, opt: dict) -> Fields:
    """Trowelled or painted wall: soft clouds plus fine stipple, amplitude `amp`."""
    amp = opt.get("amp", 1.0)
    clouds = noise.fbm(p, octaves=5, seed=seed)
    stipple = noise.value_noise(p * 40.0, seed + 1)
    t = 0.5 + amp * (0.9 * clouds + 0.12 * stipple)
    return _unit(t), _unit(0.5 + 0.6 * clouds + 0.3 * stipple)


def brushed(p: np.ndarray, n: np.ndarray, seed: int, opt: dict) -> Fields:
    """Brushed metal: fine streaks along the in-plane u axis, faint smudges."""
    u, v, w = planar(p, n)
    q = np.stack([u * 0.5, v * 80.0, w * 80.0], axis=1).astype(np.float32)
    fine = noise.value_noise(q * np.float32([2.0, 3.1, 3.1]), seed + 1)
    streak = 0.6 * noise.value_noise(q, seed) + 0.4 * fine
    smudge = noise.fbm(p, octaves=3, seed=seed + 2)
    t = 0.5 + 0.35 * streak + 0.4 * smudge
    return _unit(t), _unit(0.5 + 0.4 * streak + 0.3 * smudge)


def polished(p: np.ndarray, n: np.ndarray, seed: int, opt: dict) -> Fields:
    """Polished or glossy surfaces: soft low-frequency wear, fingerprints and glaze pooling."""
    wear = noise.fbm(p, octaves=4, seed=seed)
    smear = noise.fbm(p * 4.0 + 31.0, octaves=3, seed=seed + 1)
    t = 0.5 + opt.get("amp", 1.2) * wear
    return _unit(t), _unit(0.5 + 1.2 * smear)


def leather(p: np.ndarray, n: np.ndarray, seed: int, opt: dict) -> Fields:
    """Pebbled grain (Worley F2 - F1 creases) over a worn, patchy tone."""
    f1, f2, _ = noise.worley(p, seed)
    crease = 1.0 - _smoothstep(0.0, 0.18, f2 - f1)
    patina = noise.fbm(p * 0.06, octaves=4, seed=seed + 1)
    t = 0.6 - 0.3 * crease + 0.9 * patina
    return _unit(t), _unit(0.4 + 0.5 * crease + 0.5 * patina)


def fibers(p: np.ndarray, n: np.ndarray, seed: int, opt: dict) -> Fields:
    """Paper and cardboard: fine fibre noise, blotches, optional corrugation stripes."""
    u, v, w = planar(p, n)
    fib = noise.value_noise(p * np.float32([40.0, 40.0, 40.0]), seed)
    blotch = noise.fbm(p, octaves=4, seed=seed + 1)
    stripes = opt.get("stripes", 0.0) * np.sin(2.0 * np.pi * v * 20.0)
    t = 0.5 + 0.12 * fib + 0.8 * blotch + 0.1 * stripes
    return _unit(t), _unit(0.5 + 0.3 * fib + 0.5 * blotch)


def speckle(p: np.ndarray, n: np.ndarray, seed: int, opt: dict) -> Fields:
    """Rubber and matte compounds: fine speckle and slow tonal variation."""
    fine = noise.value_noise(p * 30.0, seed)
    slow = noise.fbm(p, octaves=4, seed=seed + 1)
    t = 0.5 + 0.15 * fine + 0.9 * slow
    return _unit(t), _unit(0.5 + 0.4 * fine + 0.4 * slow)


PATTERNS: dict[str, Pattern] = {
    "wood": wood, "planks": planks, "parquet": parquet, "marble": marble, "granite": granite,
    "slate": slate, "tiles": tiles, "weave": weave, "pile": pile, "concrete": concrete,
    "plaster": plaster, "brushed": brushed, "polished": polished, "leather": leather,
    "fibers": fibers, "speckle": speckle,
}
