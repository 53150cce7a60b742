"""Seeded synthetic height fields for benchmarks (nothing is written to disk).

Each generator is a pure function of its arguments: the same seed gives the same array.

* :func:`hills`: a sum of 30 Gaussian bumps of random widths plus a little white noise.
* :func:`fbm`: fractional Brownian terrain by spectral synthesis (power ~ f^-beta).
* :func:`terraces`: fbm quantised into flat steps with sloped risers (like stepped disparity
  maps or terraced fields), plus faint noise.
* :func:`ridged`: a ridged multifractal-like field, ``1 - |fbm|``, sharp crests and smooth
  valleys.

Run ``python data_gen/synthetic_terrain.py`` to print a summary of each.
"""

from __future__ import annotations

import numpy as np


def hills(H: int = 512, W: int = 512, seed: int = 0) -> np.ndarray:
    """(H, W) float64 heights in about [0, 2]."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:H, 0:W] / max(H, W)
    z = np.zeros((H, W))
    for _ in range(30):
        cy, cx, w, a = rng.random(4)
        z += a * np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / (0.002 + 0.03 * w))
    return z + 0.005 * rng.standard_normal((H, W))


def fbm(H: int = 384, W: int = 384, seed: int = 1, beta: float = 2.4) -> np.ndarray:
    """(H, W) float64 fractal terrain scaled to [0, 100]."""
    rng = np.random.default_rng(seed)
    fy = np.fft.fftfreq(H)[:, None]
    fx = np.fft.rfftfreq(W)[None, :]
    f = np.hypot(fy, fx)
    f[0, 0] = 1.0
    amp = f ** (-beta / 2.0)
    amp[0, 0] = 0.0
    spec = amp * (rng.standard_normal(amp.shape) + 1j * rng.standard_normal(amp.shape))
    z = np.fft.irfft2(spec, s=(H, W))
    z -= z.min()
    return 100.0 * z / z.max()


def terraces(H: int = 256, W: int = 256, seed: int = 2, steps: int = 7) -> np.ndarray:
    """(H, W) float64: fbm in ``steps`` flat levels joined by steep ramps, plus noise."""
    rng = np.random.default_rng(seed + 1000)
    z = fbm(H, W, seed, beta=3.0) / 100.0 * steps
    level = np.floor(z)
    ramp = np.clip((z - level - 0.85) / 0.15, 0.0, 1.0)  # the last 15 % of each step rises
    return 10.0 * (level + ramp) + 0.05 * rng.standard_normal((H, W))


def ridged(H: int = 320, W: int = 320, seed: int = 3) -> np.ndarray:
    """(H, W) float64 in [0, 50]: crests where an fbm field crosses its median."""
    z = fbm(H, W, seed, beta=2.6)
    r = 1.0 - np.abs(z - np.median(z)) / 50.0
    return 50.0 * np.clip(r, 0.0, 1.0) ** 2


GENERATORS = {"hills": hills, "fbm": fbm, "terraces": terraces, "ridged": ridged}


if __name__ == "__main__":
    for name, gen in GENERATORS.items():
        z = gen()
        print(f"{name:<9} {z.shape} min {z.min():.3f} max {z.max():.3f} std {z.std():.3f}")
