"""Seeded, vectorized 3D noise over (N, 3) point arrays: value, gradient (Perlin), fBm,
turbulence and cellular (Worley) noise.

All functions are pure numpy, deterministic given `seed`, and take points in noise units
(one lattice cell per unit); callers divide world coordinates by a feature size first.
Outputs are float32 of shape (N,).
"""

from __future__ import annotations

import numpy as np

# Large odd multipliers decorrelate the three lattice axes before the integer mix.
_PX, _PY, _PZ = np.uint32(0x8DA6B343), np.uint32(0xD8163841), np.uint32(0xCB1AB31F)
_M1, _M2 = np.uint32(0x7FEB352D), np.uint32(0x846CA68B)

# Perlin's 12 cube-edge gradients, padded to 16 so a 4-bit hash indexes them directly.
_GRAD = np.array(
    [[1, 1, 0], [-1, 1, 0], [1, -1, 0], [-1, -1, 0], [1, 0, 1], [-1, 0, 1], [1, 0, -1], [-1, 0, -1],
     [0, 1, 1], [0, -1, 1], [0, 1, -1], [0, -1, -1], [1, 1, 0], [-1, 1, 0], [0, -1, 1], [0, -1, -1]],
    dtype=np.float32,
)
_GX, _GY, _GZ = (np.ascontiguousarray(_GRAD[:, k]) for k in range(3))


def _mix(h: np.ndarray) -> np.ndarray:
    """Avalanche a uint32 array (lowbias32 finalizer)."""
    h = h ^ (h >> np.uint32(16))
    h = h * _M1
    h = h ^ (h >> np.uint32(15))
    h = h * _M2
    return h ^ (h >> np.uint32(16))


def _seed32(seed: int) -> np.uint32:
    return np.uint32((int(seed) * 0x9E3779B1 + 0x632BE5AB) & 0xFFFFFFFF)


def hash3(ix: np.ndarray, iy: np.ndarray, iz: np.ndarray, seed: int = 0) -> np.ndarray:
    """Hash integer lattice coordinates (any int arrays, same shape) to uint32."""
    with np.errstate(over="ignore"):
        h = (ix.astype(np.uint32) * _PX) ^ (iy.astype(np.uint32) * _PY) ^ (iz.astype(np.uint32) * _PZ)
        return _mix(h ^ _seed32(seed))


def cell_random(cells: np.ndarray, seed: int = 0) -> np.ndarray:
    """Uniform [0, 1) float32 per integer cell; `cells` is (N, 3) ints (or floats floored)."""
    c = np.floor(cells).astype(np.int64)
    h = hash3(c[:, 0], c[:, 1], c[:, 2], seed)
    return (h >> np.uint32(8)).astype(np.float32) * np.float32(1.0 / (1 << 24))


def _split(points: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Integer cell and fractional offset per axis, as lists of (N,) arrays."""
    p = np.asarray(points, dtype=np.float32)
    fl = np.floor(p)
    cell = fl.astype(np.int32)
    frac = p - fl
    return [cell[:, k] for k in range(3)], [frac[:, k] for k in range(3)]


def _fade(t: np.ndarray) -> np.ndarray:
    """Quintic smoothstep 6t^5 - 15t^4 + 10t^3 (C2 continuous lattice blending)."""
    return t * t * t * (t * (t * 6.0 - 15.0) + 10.0)


def _corner_hashes(cell: list[np.ndarray], seed: int) -> list[np.ndarray]:
    """uint32 hashes of the 8 corners of each point's cell, index = dx + 2 dy + 4 dz."""
    with np.errstate(over="ignore"):
        hx = [(cell[0] + d).astype(np.uint32) * _PX for d in (0, 1)]
        hy = [(cell[1] + d).astype(np.uint32) * _PY for d in (0, 1)]
        hz = [(cell[2] + d).astype(np.uint32) * _PZ ^ _seed32(seed) for d in (0, 1)]
        return [_mix(hx[i & 1] ^ hy[(i >> 1) & 1] ^ hz[i >> 2]) for i in range(8)]


def _trilerp(c: list[np.ndarray], u: np.ndarray, v: np.ndarray, w: np.ndarray) -> np.ndarray:
    x00 = c[0] + u * (c[1] - c[0])
    x10 = c[2] + u * (c[3] - c[2])
    x01 = c[4] + u * (c[5] - c[4])
    x11 = c[6] + u * (c[7] - c[6])
    y0 = x00 + v * (x10 - x00)
    y1 = x01 + v * (x11 - x01)
    return (y0 + w * (y1 - y0)).astype(np.float32)


def value_noise(points: np.ndarray, seed: int = 0) -> np.ndarray:
    """Value noise in [-1, 1]: random lattice values, quintic-interpolated. points (N, 3)."""
    cell, frac = _split(points)
    hs = _corner_hashes(cell, seed)
    vals = [(h >> np.uint32(8)).astype(np.float32) * np.float32(2.0 / (1 << 24)) - 1.0 for h in hs]
    return _trilerp(vals, *(_fade(f) for f in frac))


def gradient_noise(points: np.ndarray, seed: int = 0) -> np.ndarray:
    """Perlin gradient noise, roughly in [-1, 1] (zero on lattice points). points (N, 3)."""
    cell, frac = _split(points)
    hs = _corner_hashes(cell, seed)
    fx, fy, fz = frac
    # Offsets from the low and high corner along each axis.
    ox, oy, oz = (fx, fx - 1.0), (fy, fy - 1.0), (fz, fz - 1.0)
    dots = []
    for i, h in enumerate(hs):
        k = (h & np.uint32(15)).astype(np.intp)
        # Dot of the corner gradient with the offset from that corner.
        dots.append(_GX.take(k) * ox[i & 1] + _GY.take(k) * oy[(i >> 1) & 1] + _GZ.take(k) * oz[i >> 2])
    return _trilerp(dots, _fade(fx), _fade(fy), _fade(fz))


def _octaves(points: np.ndarray, octaves: int, lacunarity: float, gain: float, seed: int,
             ridged: bool) -> np.ndarray:
    """Amplitude-normalized sum of gradient-noise octaves (of |noise| when ridged)."""
    p = np.asarray(points, dtype=np.float32)
    total = np.zeros(len(p), dtype=np.float32)
    amp, freq, norm = 1.0, 1.0, 0.0
    for o in range(octaves):
        # A fixed per-octave shift keeps lattice zeros of different octaves from aligning.
        n = gradient_noise(p * np.float32(freq) + np.float32(17.31 * o), seed + 7919 * o)
        total += np.float32(amp) * (np.abs(n) if ridged else n)
        norm += amp
        amp *= gain
        freq *= lacunarity
    return total / np.float32(norm)


def fbm(points: np.ndarray, octaves: int = 5, lacunarity: float = 2.0, gain: float = 0.5,
        seed: int = 0) -> np.ndarray:
    """Fractal Brownian motion of gradient noise, normalized by total amplitude: (N,) in [-1, 1]."""
    return _octaves(points, octaves, lacunarity, gain, seed, ridged=False)


def turbulence(points: np.ndarray, octaves: int = 5, lacunarity: float = 2.0, gain: float = 0.5,
               seed: int = 0) -> np.ndarray:
    """Sum of |gradient noise| over octaves, normalized: (N,) in [0, 1], ridged features."""
    return np.clip(_octaves(points, octaves, lacunarity, gain, seed, ridged=True), 0.0, 1.0)


def worley(points: np.ndarray, seed: int = 0,
           jitter: float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cellular noise with one feature point per unit cell.

    Returns (f1, f2, cell_id): the distances (N,) float32 to the nearest and second-nearest
    feature points and the uint32 hash of the nearest point's cell (a stable per-cell id).
    `jitter` in [0, 1] scales how far feature points move from cell centres.
    """
    cell, frac = _split(points)
    n = len(frac[0])
    f1 = np.full(n, np.inf, dtype=np.float32)
    f2 = np.full(n, np.inf, dtype=np.float32)
    ids = np.zeros(n, dtype=np.uint32)
    j = np.float32(jitter / (1 << 24))
    for dz in (-1, 0, 1):
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                h = hash3(cell[0] + dx, cell[1] + dy, cell[2] + dz, seed)
                # Three feature coordinates from three re-mixed hashes of the same cell.
                ox = dx + 0.5 + ((h >> np.uint32(8)).astype(np.float32) * j - 0.5 * jitter) - frac[0]
                h2 = _mix(h)
                oy = dy + 0.5 + ((h2 >> np.uint32(8)).astype(np.float32) * j - 0.5 * jitter) - frac[1]
                h3 = _mix(h2)
                oz = dz + 0.5 + ((h3 >> np.uint32(8)).astype(np.float32) * j - 0.5 * jitter) - frac[2]
                d = ox * ox + oy * oy + oz * oz
                closer = d < f1
                f2 = np.where(closer, f1, np.minimum(f2, d))
                ids = np.where(closer, h, ids)
                f1 = np.where(closer, d, f1)
    return np.sqrt(f1), np.sqrt(f2), ids
