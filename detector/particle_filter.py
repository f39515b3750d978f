"""Particle-filter steps over arrays: initialisation, diffusion, resampling, sample size.

A particle is an image position (x, y) in pixels of the reference CCD (PAPER.md 4.2). Every
stochastic step comes as a pair: a function taking ``rng`` that draws its random numbers
first, and a pure, vectorised kernel that takes those numbers (so tests feed it fixed
inputs). Positions stay inside the image ``[0, width - 1] x [0, height - 1]``.
"""

from __future__ import annotations

import numpy as np

from pfmf.errors import InputError, UnknownNameError


def _check_size(width: int, height: int) -> None:
    if width < 1 or height < 1:
        raise InputError(f"image size must be at least 1 x 1 pixels, got {width} x {height}")


# --- initialisation --------------------------------------------------------------------------
def uniform_positions(u: np.ndarray, *, width: int, height: int) -> np.ndarray:
    """Pure kernel: uniforms u (N, 2) in [0, 1) -> positions (N, 2) float64 in the image."""
    _check_size(width, height)
    u = np.asarray(u, dtype=np.float64)
    return u * np.array([width - 1, height - 1], dtype=np.float64)


def init_uniform(rng: np.random.Generator, n: int, *, width: int, height: int) -> np.ndarray:
    """N particles uniformly at random over a width x height image -> (N, 2) float64."""
    if n < 1:
        raise InputError(f"number of particles must be at least 1, got {n}")
    return uniform_positions(rng.random((n, 2)), width=width, height=height)


def init_around(rng: np.random.Generator, n: int, centre_xy, *, sigma_px: float, width: int,
                height: int) -> np.ndarray:
    """N particles Gaussian around ``centre_xy`` (2,) with std ``sigma_px`` -> (N, 2)."""
    if n < 1:
        raise InputError(f"number of particles must be at least 1, got {n}")
    centre = np.broadcast_to(np.asarray(centre_xy, dtype=np.float64), (n, 2))
    return diffuse(rng, centre, sigma_px=sigma_px, width=width, height=height)


# --- diffusion -------------------------------------------------------------------------------
def reflect_into(xy: np.ndarray, *, width: int, height: int) -> np.ndarray:
    """Pure kernel: positions (N, 2) reflected at the image borders, then clipped -> (N, 2).

    A particle that would leave by d pixels comes back in by d; one so far out that the
    reflection overshoots the other border is clipped to it.
    """
    _check_size(width, height)
    hi = np.array([width - 1, height - 1], dtype=np.float64)
    xy = np.asarray(xy, dtype=np.float64)
    out = np.where(xy < 0, -xy, xy)
    out = np.where(out > hi, 2 * hi - out, out)
    return np.clip(out, 0.0, hi)


def diffuse_kernel(xy: np.ndarray, z: np.ndarray, *, sigma_px, width: int,
                   height: int) -> np.ndarray:
    """Pure kernel: xy (N, 2) + sigma_px * z (N, 2) standard normals, kept in the image.

    ``sigma_px`` is a scalar or (N,) per-particle std in pixels.
    """
    sigma = np.asarray(sigma_px, dtype=np.float64)
    if sigma.ndim == 1:
        sigma = sigma[:, None]
    return reflect_into(np.asarray(xy, dtype=np.float64) + sigma * z, width=width,
                        height=height)


def diffuse(rng: np.random.Generator, xy: np.ndarray, *, sigma_px, width: int,
            height: int) -> np.ndarray:
    """Gaussian random walk of every particle (std ``sigma_px`` pixels) -> (N, 2)."""
    xy = np.asarray(xy, dtype=np.float64)
    return diffuse_kernel(xy, rng.standard_normal(xy.shape), sigma_px=sigma_px, width=width,
                          height=height)


# --- weights ---------------------------------------------------------------------------------
def normalise(weights: np.ndarray) -> np.ndarray:
    """Non-negative weights (N,) -> summing to 1 (uniform when all are zero or not finite)."""
    w = np.asarray(weights, dtype=np.float64)
    if w.ndim != 1 or w.size == 0:
        raise InputError(f"weights must be a non-empty 1-D array, got shape {w.shape}")
    w = np.where(np.isfinite(w) & (w > 0), w, 0.0)
    total = w.sum()
    if total <= 0:
        return np.full(w.size, 1.0 / w.size)
    return w / total


def effective_sample_size(weights: np.ndarray) -> float:
    """1 / sum(w^2) of the normalised weights: N for uniform weights, 1 for a single one."""
    w = normalise(weights)
    return float(1.0 / np.dot(w, w))


# --- resampling ------------------------------------------------------------------------------
def inverse_cdf(weights: np.ndarray, u_sorted: np.ndarray) -> np.ndarray:
    """Pure kernel: indices (M,) of the particles whose cumulative weight first exceeds each
    of the sorted uniforms ``u_sorted`` (M,) in [0, 1)."""
    cdf = np.cumsum(normalise(weights))
    cdf[-1] = 1.0  # guard against rounding: every u < 1 finds an index
    idx = np.searchsorted(cdf, np.asarray(u_sorted, dtype=np.float64), side="right")
    return np.minimum(idx, cdf.size - 1)


def systematic_indices(weights: np.ndarray, u0: float, n: int | None = None) -> np.ndarray:
    """Pure kernel: systematic resampling with offset ``u0`` in [0, 1) -> (n,) indices."""
    n = len(weights) if n is None else n
    if n < 1:
        raise InputError(f"number of particles must be at least 1, got {n}")
    return inverse_cdf(weights, (u0 + np.arange(n)) / n)


def residual_indices(weights: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Pure kernel: residual resampling with uniforms ``u`` (N,) in [0, 1) -> (N,) indices.

    floor(N w_i) copies of particle i are kept deterministically; the R remaining slots are
    filled by multinomial draws (the first R of ``u``, sorted) from the residual weights.
    """
    w = normalise(weights)
    n = w.size
    copies = np.floor(n * w + 1e-9).astype(np.int64)  # N w = 0.999... of equal weights
    kept = np.repeat(np.arange(n), copies)
    r = n - kept.size
    if r == 0:
        return kept
    residual = np.maximum(n * w - copies, 0.0)
    extra = inverse_cdf(residual, np.sort(np.asarray(u, dtype=np.float64)[:r]))
    return np.concatenate([kept, extra])


def grouped_indices(weights: np.ndarray, groups: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Pure kernel: systematic resampling *inside* each group -> (N,) indices.

    ``groups`` (N,) int labels; ``u`` (N,) uniforms in [0, 1), of which the entry at each
    group's first particle (in the order given) is that group's offset. Every group keeps
    its particle count; within a group particles are drawn in proportion to their weights
    (uniformly when they are all zero). Slots are filled group by group, ascending label.
    """
    w = np.asarray(weights, dtype=np.float64)
    g = np.asarray(groups)
    n = w.size
    if g.shape != (n,) or np.shape(u) != (n,):
        raise InputError(f"weights, groups and u must all be (N,), got {w.shape}, {g.shape}, "
                         f"{np.shape(u)}")
    w = np.where(np.isfinite(w) & (w > 0), w, 0.0)
    order = np.argsort(g, kind="stable")
    gs, ws = g[order], w[order]
    labels, start, counts = np.unique(gs, return_index=True, return_counts=True)
    rank = np.repeat(np.arange(labels.size), counts)
    total = np.add.reduceat(ws, start)
    flat = total <= 0
    ws = np.where(flat[rank], 1.0, ws)
    total = np.where(flat, counts, total)
    cdf = np.cumsum(ws / total[rank])  # each group's share sums to 1: cdf = rank + within
    cdf[start + counts - 1] = rank[start + counts - 1] + 1.0  # each group ends exactly at +1
    offsets = np.asarray(u, dtype=np.float64)[order][start]
    j = np.arange(n) - np.repeat(start, counts)
    targets = rank + (offsets[rank] + j) / counts[rank]
    idx = np.minimum(np.searchsorted(cdf, targets, side="right"), n - 1)
    return order[idx]


def resample_mixture(rng: np.random.Generator, weights: np.ndarray, groups: np.ndarray, *,
                     local_fraction: float, scheme: str = "systematic") -> np.ndarray:
    """(N,) indices: each slot, with probability ``local_fraction``, from the resampling
    inside its particle's group (``grouped_indices``: modes keep their particles), else from
    the global resampling (``resample``: particles move to the best modes)."""
    n = len(weights)
    u_local = rng.random(n)
    pick_local = rng.random(n) < local_fraction
    glob = resample(rng, weights, scheme=scheme)
    local = grouped_indices(weights, groups, u_local)
    # slot k of the local draw belongs to the k-th particle in group order; pair it with
    # the k-th global slot so that the mixture keeps N particles
    return np.where(pick_local, local, glob)


def resample(rng: np.random.Generator, weights: np.ndarray, *,
             scheme: str = "systematic") -> np.ndarray:
    """Indices (N,) of the particles kept, drawn with ``scheme`` (systematic or residual)."""
    n = len(weights)
    if scheme == "systematic":
        return systematic_indices(weights, float(rng.random()))
    if scheme == "residual":
        return residual_indices(weights, rng.random(n))
    raise UnknownNameError("resampling scheme", scheme, ("systematic", "residual"))


def annealed_sigma(start_px: float, end_px: float, iteration: int, n_iterations: int) -> float:
    """Diffusion std of round ``iteration`` (0-based) of ``n_iterations``: geometric from
    ``start_px`` to ``end_px`` (pixels)."""
    if n_iterations <= 1:
        return float(end_px)
    if start_px <= 0 or end_px <= 0:
        return float(start_px + (end_px - start_px) * iteration / (n_iterations - 1))
    t = iteration / (n_iterations - 1)
    return float(start_px * (end_px / start_px) ** t)
