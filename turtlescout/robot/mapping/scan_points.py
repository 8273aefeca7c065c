"""A scan as the GMapping filter uses it: the points it adds and the beams it matches.

:class:`Beams` is one scan, prepared (:meth:`~.gmapping.GMappingMapper._prepare`):
the free-space samples and hit points it adds to the particles' maps (sensor frame),
and the beams the scan matcher reads. :class:`ScanCells` is where those points fall
in the particles' maps once placed at the particles' poses: what the scan matchers
(:mod:`.matchers`) and the beam counting (:mod:`.beam_thinning`) write.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Beams:
    """One scan, prepared: map-integration points in the sensor frame, matched beams.

    Attributes
    ----------
    free_x, free_y : (f,) arrays
        Free-space samples along the beams (m, sensor frame); empty when the particle
        maps count hits only.
    hit_x, hit_y : (h,) arrays
        Beam endpoints added to the maps as hits (m, sensor frame).
    match_x, match_y : (b,) arrays
        Endpoints of the matched beams (m, base frame).
    match_angle, match_range : (b,) arrays
        The same beams' bearings (rad, sensor frame) and ranges (m).
    """

    free_x: np.ndarray
    free_y: np.ndarray
    hit_x: np.ndarray
    hit_y: np.ndarray
    match_x: np.ndarray
    match_y: np.ndarray
    match_angle: np.ndarray
    match_range: np.ndarray


@dataclass
class ScanCells:
    """The cells a scan's points fall in, for every integrated particle (all on the map).

    Attributes
    ----------
    grid, row, col : (k,) int arrays
        Particle (grid) index and cell of every point: the free samples and hits of
        each particle in turn.
    flat : (k,) int array
        The same cells' flat pool indices (:meth:`~.tiles.TileStore.flat_index`).
    is_hit : (k,) bool array
        Which points are hits (the rest are free-space samples).
    hit_grid, hit_flat : (h,) int arrays
        ``grid`` and ``flat`` of the hits.
    hit_x, hit_y : (h,) arrays
        The hit points (m, map frame).
    """

    grid: np.ndarray
    row: np.ndarray
    col: np.ndarray
    flat: np.ndarray
    is_hit: np.ndarray
    hit_grid: np.ndarray
    hit_flat: np.ndarray
    hit_x: np.ndarray
    hit_y: np.ndarray
