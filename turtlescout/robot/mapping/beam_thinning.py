"""Which beams of a scan the GMapping filter adds to its maps, and how they count.

Two strategies behind :class:`BeamThinning`, chosen once from
``GMappingParams.thin_beams``:

* :class:`EveryBeam` (GMapping): every beam's endpoint, every free-space sample, and
  every point counts, however many share a cell;
* :class:`ThinBeams` (turtlescout's ``thin-beams`` option): neighbouring endpoints
  about ``hit_spacing`` cells apart and free-space samples about ``free_spacing``
  cells apart, keeping every k-th beam with k a power of two chosen per distance
  (:func:`power_of_two_stride`), the offsets rotating from scan to scan; each cell
  counts once per scan.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

# beams: the coarsest thinning. A power of two, so that the strides of neighbouring
# distances nest; near the sensor, where beams crowd, every 64th still counts (tuned).
MAX_STRIDE = 64
# cells: the distance a free-space sample at the sensor (distance 0) is taken to be
# at, so that it gets the coarsest stride rather than a division by zero
MIN_SAMPLE_DISTANCE_CELLS = 1e-9
# one count, in the counts' dtype: ``np.add.at`` with a Python float takes a casting
# path many times slower
ONE = np.float32(1.0)


def power_of_two_stride(ratio: np.ndarray) -> np.ndarray:
    """The largest power of two at most ``ratio`` (between 1 and :data:`MAX_STRIDE`)."""
    e = np.floor(np.log2(np.clip(ratio, 1.0, MAX_STRIDE)))
    return (2 ** e.astype(np.int64)).astype(np.int64)


class BeamThinning(Protocol):
    """Which beams a scan adds to the particles' maps, and how their points count."""

    def hit_beams(self, hit: np.ndarray, ranges: np.ndarray, angle_increment: float,
                  offset: int) -> np.ndarray:
        """The beams whose endpoints are added as hits.

        Parameters
        ----------
        hit : (n,) bool array
            The beams with a usable endpoint.
        ranges : (n,) array
            The scan's ranges (m).
        angle_increment : float
            Angle between neighbouring beams (rad).
        offset : int
            Rotates the thinning from scan to scan (the count of processed scans).
        """
        ...

    def sample_strides(self, along: np.ndarray, angle_increment: float) -> np.ndarray:
        """Per free-space sample distance ``along`` (cells from the sensor): keep every
        k-th beam's sample there, ``k`` an int64 array."""
        ...

    def count(self, hits: np.ndarray, visits: np.ndarray, flat: np.ndarray,
              hit_flat: np.ndarray) -> None:
        """Add a scan's points to the flat hit and visit counts: every point visits
        its cell ``flat``, every hit also hits ``hit_flat``."""
        ...


class EveryBeam:
    """GMapping's integration: every beam, every sample, every point counts."""

    def hit_beams(self, hit: np.ndarray, ranges: np.ndarray, angle_increment: float,
                  offset: int) -> np.ndarray:
        """All of ``hit``."""
        return hit

    def sample_strides(self, along: np.ndarray, angle_increment: float) -> np.ndarray:
        """1: every beam's samples."""
        return np.ones(along.size, dtype=np.int64)

    def count(self, hits: np.ndarray, visits: np.ndarray, flat: np.ndarray,
              hit_flat: np.ndarray) -> None:
        """Every point counts, repeats too."""
        np.add.at(visits, flat, ONE)
        np.add.at(hits, hit_flat, ONE)


class ThinBeams:
    """Thinned integration (the ``thin-beams`` option).

    Parameters
    ----------
    delta : float
        Map resolution (m).
    hit_spacing, free_spacing : float
        Aimed-at distance (cells) between neighbouring kept endpoints, and between
        neighbouring kept free-space samples.
    """

    def __init__(self, delta: float, hit_spacing: float, free_spacing: float):
        self.delta = delta
        self.hit_spacing, self.free_spacing = hit_spacing, free_spacing

    def hit_beams(self, hit: np.ndarray, ranges: np.ndarray, angle_increment: float,
                  offset: int) -> np.ndarray:
        """Every k-th beam of ``hit``, keeping endpoints about ``hit_spacing`` cells apart."""
        idx = np.arange(len(ranges))
        rc = np.where(hit, ranges, self.delta) / self.delta
        stride = power_of_two_stride(self.hit_spacing / (angle_increment * rc))
        return hit & ((idx - offset) % stride == 0)

    def sample_strides(self, along: np.ndarray, angle_increment: float) -> np.ndarray:
        """The power of two that keeps samples about ``free_spacing`` cells apart."""
        return power_of_two_stride(
            self.free_spacing
            / (angle_increment * np.maximum(along, MIN_SAMPLE_DISTANCE_CELLS)))

    def count(self, hits: np.ndarray, visits: np.ndarray, flat: np.ndarray,
              hit_flat: np.ndarray) -> None:
        """Buffered: each cell counts once per scan."""
        visits[flat] += 1.0
        hits[hit_flat] += 1.0
