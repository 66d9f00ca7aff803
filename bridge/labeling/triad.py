"""Find the rigid back-of-hand triad among unlabeled points (for PalmP and hand splitting).

A triangle of points matches the triad when its side lengths equal the template's (mm) up to
one scale factor within ``scale_range`` (hand and glove sizes differ) and a tolerance
``tol_mm`` per side (skin and tracker noise). Candidates are ranked by their worst side error.
"""

from __future__ import annotations

from functools import cache
from itertools import combinations, permutations
from typing import NamedTuple

import numpy as np

from ..errors import TriadNotFound
from . import compiled
from .matching import distances_mm, squared_norms

DEFAULT_TOL_MM = 7.5
"""3 sigma of the per-frame side-length noise seen in han2018 (about 2.5 mm)."""
DEFAULT_SCALE_RANGE = (0.75, 1.35)
_PERMS = np.array(list(permutations(range(3))))
_VECTOR_LIMIT = 40


class TriadMatch(NamedTuple):
    """A candidate triad: point indices in template order, worst side error (mm), scale."""

    indices: tuple[int, int, int]
    error_mm: float
    scale: float


@cache
def _all_triples(n: int) -> np.ndarray:
    """Every (i, j, k), i < j < k < n; shape (C(n, 3), 3)."""
    return np.array(list(combinations(range(n), 3)), dtype=np.int64).reshape(-1, 3)


def _triangles(ok_edge: np.ndarray) -> np.ndarray:
    """All (i, j, k), i < j < k, whose three edges are allowed; shape (T, 3)."""
    n = len(ok_edge)
    if n <= _VECTOR_LIMIT:
        t = _all_triples(n)
        keep = ok_edge[t[:, 0], t[:, 1]] & ok_edge[t[:, 1], t[:, 2]] & ok_edge[t[:, 0], t[:, 2]]
        return t[keep]
    upper = np.triu(ok_edge, 1)
    out = []
    for i in range(n - 2):
        js = np.flatnonzero(upper[i])
        if len(js) < 2:
            continue
        jj, kk = np.meshgrid(js, js, indexing="ij")
        keep = (jj < kk) & upper[jj, kk]
        out.append(np.stack([np.full(keep.sum(), i), jj[keep], kk[keep]], axis=1))
    return np.concatenate(out) if out else np.empty((0, 3), dtype=np.int64)


def _scored(points, sides_mm, tol_mm, scale_range):
    """Matching triangles as arrays (roles (K, 3) point indices, error (K,), scale (K,)),
    best first.
    """
    finite = np.flatnonzero(np.isfinite(points).all(axis=1))
    p = points[finite]
    t = np.asarray(sides_mm, dtype=np.float64)
    d = distances_mm(p, p)
    lo, hi = t.min() * scale_range[0] - tol_mm, t.max() * scale_range[1] + tol_mm
    tri = _triangles((d > lo) & (d < hi))
    roles = tri[:, _PERMS]  # (T, 6, 3): vertex roles (a, b, c) for each permutation
    a, b, c = roles[..., 0], roles[..., 1], roles[..., 2]
    sides = np.stack([d[a, b], d[b, c], d[a, c]], axis=-1)  # (T, 6, 3)
    err, scale = side_errors(sides, t, scale_range)
    best = err.argmin(axis=1)
    rows = np.arange(len(tri))
    err, scale, roles = err[rows, best], scale[rows, best], roles[rows, best]
    keep = np.flatnonzero(err <= tol_mm)
    keep = keep[np.argsort(err[keep])]
    return finite[roles[keep]], err[keep], scale[keep]


def side_errors(sides: np.ndarray, template: np.ndarray,
                scale_range: tuple[float, float] = DEFAULT_SCALE_RANGE
                ) -> tuple[np.ndarray, np.ndarray]:
    """(worst side error (...) mm, scale (...)) of triangles with side lengths sides (..., 3)
    mm against the template's (3,) mm at the least-squares scale clipped to scale_range. Sums
    written elementwise (matmul's last bits vary with the machine), as the compiled kernel.
    """
    t0, t1, t2 = (float(x) for x in template)
    fit = (sides[..., 0] * t0 + sides[..., 1] * t1) + sides[..., 2] * t2
    scale = np.clip(fit / ((t0 * t0 + t1 * t1) + t2 * t2), *scale_range)
    return np.abs(sides - scale[..., None] * np.asarray(template)).max(axis=-1), scale


def triangle_errors(triangles: np.ndarray, template: tuple[float, float, float],
                    scale_range: tuple[float, float] = DEFAULT_SCALE_RANGE) -> np.ndarray:
    """(T,) worst side errors (mm) of triangles (T, 3, 3) mm (points in template order: sides
    p0-p1, p1-p2, p0-p2) against the template (``side_errors``). Compiled
    (``_view_kernel.triangle_errors``, the same bits) when built.
    """
    if compiled.kernel is not None and compiled.float64(triangles):
        return compiled.kernel.triangle_errors(triangles, np.asarray(template, dtype=np.float64),
                                               *scale_range)
    return _triangle_errors_numpy(triangles, template, scale_range)


def _triangle_errors_numpy(triangles: np.ndarray, template: tuple[float, float, float],
                           scale_range: tuple[float, float] = DEFAULT_SCALE_RANGE
                           ) -> np.ndarray:
    """``triangle_errors`` in numpy (the kernel's reference)."""
    sides = np.sqrt(squared_norms(triangles[:, [0, 1, 0]] - triangles[:, [1, 2, 2]]))
    return side_errors(sides, np.asarray(template, dtype=np.float64), scale_range)[0]


def triad_candidates(
    points: np.ndarray,
    sides_mm: tuple[float, float, float],
    tol_mm: float = DEFAULT_TOL_MM,
    scale_range: tuple[float, float] = DEFAULT_SCALE_RANGE,
) -> list[TriadMatch]:
    """Every triangle of points (N, 3) mm that matches the triad, best first.

    sides_mm: template side lengths (p0-p1, p1-p2, p0-p2) in mm. Non-finite points are ignored.
    """
    roles, err, scale = _scored(points, sides_mm, tol_mm, scale_range)
    return [TriadMatch(tuple(map(int, r)), float(e), float(s))
            for r, e, s in zip(roles, err, scale)]


def find_triads(
    points: np.ndarray,
    sides_mm: tuple[float, float, float],
    max_count: int = 1,
    tol_mm: float = DEFAULT_TOL_MM,
    scale_range: tuple[float, float] = DEFAULT_SCALE_RANGE,
) -> list[TriadMatch]:
    """Up to max_count disjoint triads, best first (greedy on the side error)."""
    found: list[TriadMatch] = []
    used: set[int] = set()
    roles, err, scale = _scored(points, sides_mm, tol_mm, scale_range)
    for r, e, s in zip(roles.tolist(), err.tolist(), scale.tolist()):
        if used.isdisjoint(r):
            found.append(TriadMatch(tuple(r), e, s))
            used.update(r)
            if len(found) == max_count:
                break
    return found


def find_triad(
    points: np.ndarray,
    sides_mm: tuple[float, float, float],
    tol_mm: float = DEFAULT_TOL_MM,
    scale_range: tuple[float, float] = DEFAULT_SCALE_RANGE,
) -> TriadMatch:
    """The best triad among points (N, 3) mm; raises TriadNotFound saying what was searched."""
    found = find_triads(points, sides_mm, 1, tol_mm, scale_range)
    if not found:
        raise TriadNotFound(len(points), tuple(sides_mm), tol_mm)
    return found[0]
