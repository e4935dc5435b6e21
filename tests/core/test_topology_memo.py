"""The topology stage's remembered judgements give what judging anew gives."""

from __future__ import annotations

import numpy as np

from point2skeleton_addon.core.skeleton import topology_fill
from point2skeleton_addon.core.skeleton.topology_discs import ShapeTests


def _wide(x: np.ndarray) -> np.ndarray:
    return np.ones(len(x))


def test_the_nearest_columns_are_a_stable_sorts_first_ones_ties_and_infinities_included():
    """Rows of small integer distances (many ties) with some infinite (a loop's own spheres):
    the partition's picks are the first columns of a stable argsort, row by row."""
    rng = np.random.default_rng(3)
    for _ in range(200):
        w, m = int(rng.integers(0, 6)), int(rng.integers(0, 9))
        d = rng.integers(0, 4, (w, m)).astype(np.float64)
        d[rng.random((w, m)) < 0.3] = np.inf
        assert np.array_equal(topology_fill._nearest(d, 3), np.argsort(d, axis=1, kind="stable")[:, :3])


def test_a_remembered_link_value_is_computed_once_and_returned_by_key():
    """Values asked for keys in any order come back by key; a key asked again is not computed
    again, and a new key among known ones is."""
    tests = ShapeTests(np.zeros((1, 3)), np.ones(1), _wide, _wide, 0.1)
    asked: list[int] = []

    def value(keys: np.ndarray):
        def compute(at: np.ndarray) -> np.ndarray:
            asked.extend(keys[at].tolist())
            return keys[at] * 0.5

        return compute

    keys = np.array([7, 3, 11])
    assert tests.remembered("v", keys, value(keys)).tolist() == [3.5, 1.5, 5.5]
    again = np.array([11, 5, 3, 7])
    assert tests.remembered("v", again, value(again)).tolist() == [5.5, 2.5, 1.5, 3.5]
    assert sorted(asked) == [3, 5, 7, 11]


def test_a_known_fill_judgement_is_the_fresh_one_per_faces():
    """A face in the plane z = 0 and two fills across its side 0-1, one folded back onto it (30
    degrees) and one continuing the sheet: the remembered judgement equals ``clear_fills`` for
    each fold, for the faces it was judged against, and a fill judged against other faces (none)
    is judged anew."""
    a = np.radians(30.0)
    c = np.array(
        [[0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, np.cos(a), np.sin(a)], [0.5, -np.cos(a), np.sin(a)]], np.float64
    )
    r = np.full(len(c), 0.01)
    face = np.array([[0, 1, 2]])
    ways = [np.array([[0, 1, 3]]), np.array([[0, 1, 4]])]
    tests = ShapeTests(c, r, _wide, _wide, 0.1)
    for fold in (60.0, 10.0, 60.0):
        folds = np.full(2, fold)
        fresh = topology_fill.clear_fills(c, r, face, ways, folds, _wide)
        assert np.array_equal(topology_fill.known_clear(tests, face, ways, folds), fresh)
    assert topology_fill.known_clear(tests, face, ways, np.full(2, 60.0)).tolist() == [False, True]
    assert topology_fill.known_clear(tests, face[:0], ways, np.full(2, 60.0)).tolist() == [True, True]
