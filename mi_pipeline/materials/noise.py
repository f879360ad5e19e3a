"""Seeded, vectorized 3D noise over (N, 3) point arrays: value, gradient (Perlin), fBm,
turbulence and cellular (Worley) noise.

NumPy arrays in, NumPy arrays out; each call is one fused Dr.Jit kernel (on the backend's
variant), with its seeds, frequencies and jitter opaque, so that one compiled kernel serves
every seed. The arithmetic is float32 and uint32 in the order a NumPy implementation would
take, and gives the same bits. Deterministic given `seed`; points are in noise units (one
lattice cell per unit): callers divide world coordinates by a feature size first. Outputs
are float32 of shape (N,) unless said otherwise.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mi_pipeline import backend

# Large odd multipliers decorrelate the three lattice axes before the integer mix.
_PX, _PY, _PZ = 0x8DA6B343, 0xD8163841, 0xCB1AB31F
_M1, _M2 = 0x7FEB352D, 0x846CA68B

# Perlin's 12 cube-edge gradients, padded to 16 so a 4-bit hash indexes them directly.
_GRAD = np.array(
    [[1, 1, 0], [-1, 1, 0], [1, -1, 0], [-1, -1, 0], [1, 0, 1], [-1, 0, 1], [1, 0, -1], [-1, 0, -1],
     [0, 1, 1], [0, -1, 1], [0, 1, -1], [0, -1, -1], [1, 1, 0], [-1, 1, 0], [0, -1, 1], [0, -1, -1]],
    dtype=np.float32,
)


def _mix(h: Any) -> Any:
    """Avalanche a uint32 array (lowbias32 finalizer); multiplications wrap modulo 2^32."""
    h = h ^ (h >> 16)
    h = h * _M1
    h = h ^ (h >> 15)
    h = h * _M2
    return h ^ (h >> 16)


def _seed32(seed: int) -> Any:
    """The opaque uint32 that a seed mixes into every hash."""
    mi = backend.mitsuba()
    import drjit as dr

    return dr.opaque(mi.UInt32, (int(seed) * 0x9E3779B1 + 0x632BE5AB) & 0xFFFFFFFF)


def _columns(a: np.ndarray, dtype: str) -> list[Any]:
    """The columns of an (N, C) array as Dr.Jit arrays of ``dtype``, at least one row long (an empty
    set is padded with a zero row: Dr.Jit cannot broadcast the opaque constants to no element)."""
    a = np.asarray(a, dtype=dtype)
    a = a if len(a) else np.zeros((1, a.shape[1]), dtype)
    return [backend.jit_array(a[:, k], dtype) for k in range(a.shape[1])]


def _points(points: np.ndarray) -> tuple[Any, Any, Any]:
    """(N, 3) points as three Dr.Jit float32 arrays."""
    return tuple(_columns(points, "float32"))


def _numpy(n: int, value: Any, dtype: Any = np.float32) -> np.ndarray:
    """The first ``n`` values of a Dr.Jit array as a NumPy array."""
    return np.asarray(value, dtype)[:n]


def _split(x: Any, y: Any, z: Any) -> tuple[list[Any], list[Any]]:
    """Integer cell (int32) and fractional offset per axis."""
    mi = backend.mitsuba()
    import drjit as dr

    floors = [dr.floor(c) for c in (x, y, z)]
    return [mi.Int32(f) for f in floors], [c - f for c, f in zip((x, y, z), floors)]


def _hash3(ix: Any, iy: Any, iz: Any, seed: int) -> Any:
    """uint32 hash of int32 lattice coordinates."""
    mi = backend.mitsuba()
    u = mi.UInt32
    return _mix((u(ix) * _PX) ^ (u(iy) * _PY) ^ (u(iz) * _PZ) ^ _seed32(seed))


def _unit(h: Any) -> Any:
    """The top 24 bits of a uint32 hash as a float32 in [0, 1)."""
    mi = backend.mitsuba()
    return mi.Float(h >> 8) * float(1.0 / (1 << 24))


def hash3(ix: np.ndarray, iy: np.ndarray, iz: np.ndarray, seed: int = 0) -> np.ndarray:
    """Hash integer lattice coordinates (any int arrays, same shape, taken modulo 2^32) to uint32."""
    shape = np.shape(ix)
    c = _columns(np.stack([np.ravel(a).astype(np.uint32) for a in (ix, iy, iz)], axis=1), "uint32")
    return _numpy(int(np.prod(shape)), _hash3(*c, seed), np.uint32).reshape(shape)


def cell_random(cells: np.ndarray, seed: int = 0) -> np.ndarray:
    """Uniform [0, 1) float32 per integer cell; `cells` is (N, 3) ints (or floats floored)."""
    c = np.floor(cells).astype(np.int64).astype(np.uint32)
    return _numpy(len(c), _unit(_hash3(*_columns(c, "uint32"), seed)))


def _fade(t: Any) -> Any:
    """Quintic smoothstep 6t^5 - 15t^4 + 10t^3 (C2 continuous lattice blending)."""
    return t * t * t * (t * (t * 6.0 - 15.0) + 10.0)


def _corner_hashes(cell: list[Any], seed: int) -> list[Any]:
    """uint32 hashes of the 8 corners of each point's cell, index = dx + 2 dy + 4 dz."""
    return [_hash3(cell[0] + (i & 1), cell[1] + ((i >> 1) & 1), cell[2] + (i >> 2), seed) for i in range(8)]


def _trilerp(c: list[Any], u: Any, v: Any, w: Any) -> Any:
    x00 = c[0] + u * (c[1] - c[0])
    x10 = c[2] + u * (c[3] - c[2])
    x01 = c[4] + u * (c[5] - c[4])
    x11 = c[6] + u * (c[7] - c[6])
    y0 = x00 + v * (x10 - x00)
    y1 = x01 + v * (x11 - x01)
    return y0 + w * (y1 - y0)


def _value(x: Any, y: Any, z: Any, seed: int) -> Any:
    cell, frac = _split(x, y, z)
    vals = [_unit(h) * 2.0 - 1.0 for h in _corner_hashes(cell, seed)]
    return _trilerp(vals, *(_fade(f) for f in frac))


def _gradient(x: Any, y: Any, z: Any, seed: int) -> Any:
    mi = backend.mitsuba()
    import drjit as dr

    cell, (fx, fy, fz) = _split(x, y, z)
    gx, gy, gz = (backend.jit_array(_GRAD[:, k]) for k in range(3))
    # Offsets from the low and high corner along each axis.
    ox, oy, oz = (fx, fx - 1.0), (fy, fy - 1.0), (fz, fz - 1.0)
    dots = []
    for i, h in enumerate(_corner_hashes(cell, seed)):
        k = h & 15
        # Dot of the corner gradient with the offset from that corner.
        dots.append(dr.gather(mi.Float, gx, k) * ox[i & 1] + dr.gather(mi.Float, gy, k) * oy[(i >> 1) & 1]
                    + dr.gather(mi.Float, gz, k) * oz[i >> 2])
    return _trilerp(dots, _fade(fx), _fade(fy), _fade(fz))


def value_noise(points: np.ndarray, seed: int = 0) -> np.ndarray:
    """Value noise in [-1, 1]: random lattice values, quintic-interpolated. points (N, 3)."""
    return _numpy(len(points), _value(*_points(points), seed))


def gradient_noise(points: np.ndarray, seed: int = 0) -> np.ndarray:
    """Perlin gradient noise, roughly in [-1, 1] (zero on lattice points). points (N, 3)."""
    return _numpy(len(points), _gradient(*_points(points), seed))


def _octaves(points: np.ndarray, octaves: int, lacunarity: float, gain: float, seed: int,
             ridged: bool) -> Any:
    """Amplitude-normalized sum of gradient-noise octaves (of |noise| when ridged), a Dr.Jit array."""
    mi = backend.mitsuba()
    import drjit as dr

    x, y, z = _points(points)
    total = dr.zeros(mi.Float, dr.width(x))
    amp, freq, norm = 1.0, 1.0, 0.0
    for o in range(octaves):
        f, shift = dr.opaque(mi.Float, np.float32(freq)), dr.opaque(mi.Float, np.float32(17.31 * o))
        # A fixed per-octave shift keeps lattice zeros of different octaves from aligning.
        n = _gradient(x * f + shift, y * f + shift, z * f + shift, seed + 7919 * o)
        total += dr.opaque(mi.Float, np.float32(amp)) * (dr.abs(n) if ridged else n)
        norm += amp
        amp *= gain
        freq *= lacunarity
    return total / dr.opaque(mi.Float, np.float32(norm))


def fbm(points: np.ndarray, octaves: int = 5, lacunarity: float = 2.0, gain: float = 0.5,
        seed: int = 0) -> np.ndarray:
    """Fractal Brownian motion of gradient noise, normalized by total amplitude: (N,) in [-1, 1]."""
    return _numpy(len(points), _octaves(points, octaves, lacunarity, gain, seed, ridged=False))


def turbulence(points: np.ndarray, octaves: int = 5, lacunarity: float = 2.0, gain: float = 0.5,
               seed: int = 0) -> np.ndarray:
    """Sum of |gradient noise| over octaves, normalized: (N,) in [0, 1], ridged features."""
    import drjit as dr

    return _numpy(len(points), dr.clip(_octaves(points, octaves, lacunarity, gain, seed, ridged=True), 0.0, 1.0))


def worley(points: np.ndarray, seed: int = 0,
           jitter: float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cellular noise with one feature point per unit cell.

    Returns (f1, f2, cell_id): the distances (N,) float32 to the nearest and second-nearest
    feature points and the uint32 hash of the nearest point's cell (a stable per-cell id).
    `jitter` in [0, 1] scales how far feature points move from cell centres.
    """
    mi = backend.mitsuba()
    import drjit as dr

    cell, frac = _split(*_points(points))
    n = dr.width(frac[0])
    f1, f2 = dr.full(mi.Float, np.inf, n), dr.full(mi.Float, np.inf, n)
    ids = dr.zeros(mi.UInt32, n)
    j = dr.opaque(mi.Float, np.float32(jitter / (1 << 24)))
    half = dr.opaque(mi.Float, np.float32(0.5 * jitter))
    for dz in (-1, 0, 1):
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                h = _hash3(cell[0] + dx, cell[1] + dy, cell[2] + dz, seed)
                # Three feature coordinates from three re-mixed hashes of the same cell.
                ox = dx + 0.5 + (mi.Float(h >> 8) * j - half) - frac[0]
                h2 = _mix(h)
                oy = dy + 0.5 + (mi.Float(h2 >> 8) * j - half) - frac[1]
                h3 = _mix(h2)
                oz = dz + 0.5 + (mi.Float(h3 >> 8) * j - half) - frac[2]
                d = ox * ox + oy * oy + oz * oz
                closer = d < f1
                f2 = dr.select(closer, f1, dr.minimum(f2, d))
                ids = dr.select(closer, h, ids)
                f1 = dr.select(closer, d, f1)
    f1, f2 = dr.sqrt(f1), dr.sqrt(f2)
    dr.eval(f1, f2, ids)
    return _numpy(len(points), f1), _numpy(len(points), f2), _numpy(len(points), ids, np.uint32)
