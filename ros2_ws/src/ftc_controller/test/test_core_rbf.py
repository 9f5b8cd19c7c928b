"""Eq. 4 Gaussian RBF network (core.rbf)."""

import numpy as np
import pytest

from ftc_controller.core import rbf


def test_grid_layout_of_the_paper_scenario_has_81_neurons_on_the_grid():
    L = rbf.grid_layout([3, 3, 3, 3], [-1, -1, -1.5, -1.5], [1, 1, 1.5, 1.5], 1.0)
    assert L.size == 81 and L.dim == 4
    assert sorted(set(L.centres[:, 2].tolist())) == [-1.5, 0.0, 1.5]
    assert len({tuple(c) for c in L.centres.tolist()}) == 81
    assert np.all(L.widths == 1.0)


def test_features_equal_the_gaussian_formula_with_batch_axes():
    L = rbf.grid_layout([2, 3, 1, 2], [-1, -1, -1, -1], [1, 1, 1, 1], 0.7)
    Z = np.random.default_rng(0).normal(size=(3, 5, 4))
    ref = np.exp(-np.sum((Z[..., None, :] - L.centres) ** 2, axis=-1) / 0.7 ** 2)
    phi = rbf.features(L, Z)
    assert phi.shape == (3, 5, 12)
    assert phi == pytest.approx(ref, rel=1e-12, abs=1e-15)
    assert rbf.features(L, Z[0, 0]) == pytest.approx(ref[0, 0], rel=1e-12, abs=1e-15)
    # at a centre phi_j = 1 exactly (never above: the expanded square is clamped)
    at = rbf.features(L, L.centres[4])
    assert at[4] == pytest.approx(1.0, abs=1e-14) and np.all(at <= 1.0)


@pytest.mark.parametrize("args", [([3, 0], [0, 0], [1, 1], 1.0), ([3], [0, 0], [1, 1], 1.0),
                                  ([3, 3], [0, 0], [1, 1], 0.0)])
def test_grid_layout_rejects_bad_grids(args):
    with pytest.raises(ValueError, match="rbf"):
        rbf.grid_layout(*args)
