"""Picklable helpers for the tiling tests (spawned pool workers import them by name)."""

from __future__ import annotations

from dataclasses import dataclass

from surfopt.tiles.source import RasterSource


@dataclass
class BrokenSource(RasterSource):
    """Reads like its array, except tile windows that start past ``(r, c)`` raise."""

    broken_from: tuple = (1, 1)

    def read(self, window):
        r0, r1, c0, c1 = window
        if r1 - r0 > 1 and c1 - c0 > 1 and r0 >= self.broken_from[0] and c0 >= self.broken_from[1]:
            raise OSError("disk on fire")
        return super().read(window)
