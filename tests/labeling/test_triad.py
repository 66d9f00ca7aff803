import numpy as np
import pytest

from bridge.errors import TriadNotFound
from bridge.labeling.triad import find_triad, find_triads, triad_candidates

SIDES = (32.8, 39.0, 37.6)


def triangle(sides, rng):
    """A triangle with the given side lengths (p0-p1, p1-p2, p0-p2), randomly placed."""
    a, b, c = sides
    x = (c**2 - b**2 + a**2) / (2 * a)
    p = np.array([[0.0, 0.0, 0.0], [a, 0.0, 0.0], [x, np.sqrt(c**2 - x**2), 0.0]])
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return p @ q.T + rng.uniform(-100, 100, size=3)


def with_clutter(tri, rng, n=12):
    """The triad hidden among points at least 120 mm from everything (no false triangles)."""
    clutter = tri.mean(0) + rng.normal(size=(n, 3)) * 400.0
    pts = np.concatenate([tri, clutter])
    order = rng.permutation(len(pts))
    return pts[order], np.argsort(order)[:3]


@pytest.mark.parametrize("seed", range(5))
def test_finds_the_triad_in_template_order(seed):
    rng = np.random.default_rng(seed)
    pts, where = with_clutter(triangle(SIDES, rng), rng)
    m = find_triad(pts, SIDES)
    assert m.indices == tuple(where)
    assert m.error_mm < 1e-6 and m.scale == pytest.approx(1.0)


def test_tolerates_3_mm_of_noise_and_other_hand_sizes():
    rng = np.random.default_rng(10)
    for scale in (0.8, 1.0, 1.25):
        tri = triangle(tuple(s * scale for s in SIDES), rng)
        tri = tri + rng.uniform(-1.5, 1.5, size=tri.shape)  # up to 3 mm on a side
        pts, where = with_clutter(tri, rng)
        m = find_triad(pts, SIDES)
        assert set(m.indices) == set(where)
        assert m.scale == pytest.approx(scale, rel=0.1)


def test_no_triad_raises_with_what_was_searched():
    rng = np.random.default_rng(11)
    pts = rng.normal(size=(10, 3)) * 500.0
    with pytest.raises(TriadNotFound, match=r"10 points.*32\.8"):
        find_triad(pts, SIDES)
    assert triad_candidates(np.empty((0, 3)), SIDES) == []
    assert find_triads(np.full((5, 3), np.nan), SIDES) == []


def test_two_disjoint_triads_for_two_hands():
    rng = np.random.default_rng(12)
    a, b = triangle(SIDES, rng), triangle(SIDES, rng) + 500.0
    pts = np.concatenate([a, b, rng.normal(size=(6, 3)) * 2000.0])
    found = find_triads(pts, SIDES, max_count=2)
    assert {frozenset(m.indices) for m in found} == {frozenset({0, 1, 2}), frozenset({3, 4, 5})}


def test_many_points_use_the_sparse_search():
    rng = np.random.default_rng(13)
    tri = triangle(SIDES, rng)
    pts, where = with_clutter(tri, rng, n=200)
    assert set(find_triad(pts, SIDES).indices) == set(where)
