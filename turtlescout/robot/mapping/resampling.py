"""Particle weights and adaptive, low-variance resampling (as in GMapping).

Log-weights are tempered before normalising: ``w_i ∝ exp((l_i - max l) / (ogain N))``
(GMapping's ``normalize``, with ``ogain`` its ``obsSigmaGain``), which smooths the
over-confident likelihood of a scan's strongly correlated beams. The filter
resamples only when the effective sample size ``N_eff = 1 / Σ w_i²`` drops below
``resampleThreshold · N``.
"""

from __future__ import annotations

import numpy as np


def normalized_weights(log_weights: np.ndarray, ogain: float) -> np.ndarray:
    """Normalised weights from accumulated log-likelihoods (GMapping ``normalize``)."""
    gain = 1.0 / (ogain * len(log_weights))
    w = np.exp(gain * (log_weights - log_weights.max()))
    return w / w.sum()


def effective_sample_size(weights: np.ndarray) -> float:
    """``N_eff = 1 / Σ w²`` of normalised weights."""
    return float(1.0 / np.sum(weights**2))


def systematic_resample(weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Parent index of each of ``len(weights)`` new particles, by low-variance
    (systematic) resampling: one random offset, then evenly spaced picks along the
    cumulative weights. Indices come out sorted; a particle of weight ``w`` gets
    ``⌊wN⌋`` or ``⌈wN⌉`` children."""
    n = len(weights)
    cum = np.cumsum(weights)
    cum[-1] = 1.0
    picks = (rng.random() + np.arange(n)) / n
    return np.searchsorted(cum, picks, side="right").astype(np.intp)
