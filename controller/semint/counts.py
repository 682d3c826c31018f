"""Where the substance is: counts in the source, in the destination, spilled, out of the source.

A point is *spilled* when it is in neither container and below the destination's rim (it fell
beside it); points above the rim outside both containers are still in flight. A point in both
volumes belongs to the source, except when the source is a board (its holding volume reaches
over the bowl).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controller.semint.scene import Scene


@dataclass(frozen=True)
class Counts:
    """Substance counts of one snapshot."""

    in_source: int
    in_destination: int
    spilled: int
    total: int

    @property
    def out_of_source(self) -> int:
        """Everything not in the source any more (poured, in flight or spilled)."""
        return self.total - self.in_source

    @property
    def in_flight(self) -> int:
        """Left the source, neither in the destination nor spilled yet (on its way)."""
        return self.out_of_source - self.in_destination - self.spilled


def count(scene: Scene, in_source: np.ndarray | None = None) -> Counts:
    """Classify every point of the substance against the two containers.

    ``in_source``: the mask of the points inside the source's volume, when the caller has it
    already (a SEMINT cycle shares it with its other measurements; see ``Context``).
    """
    pts = scene.points
    n = len(pts)
    if n == 0:
        return Counts(0, 0, 0, 0)
    in_dst = scene.destination.contains(pts)
    in_src = scene.source.contains(pts) if in_source is None else in_source
    if scene.source.room_above:
        # a board's holding volume reaches over the bowl it is tipped into: what lies in the
        # bowl is in the bowl, even under the board's far end
        in_src = in_src & ~in_dst  # not in place: the caller's mask stays the volume's
    else:
        in_dst = in_dst & ~in_src
    below_rim = pts[:, 2] < scene.destination.top_z()
    spilled = below_rim & ~(in_src | in_dst)
    return Counts(_ones(in_src), _ones(in_dst), _ones(spilled), n)


def _ones(mask: np.ndarray) -> int:
    """How many points a mask selects (``count_nonzero``: a quarter of ``sum``'s cost)."""
    return int(np.count_nonzero(mask))
