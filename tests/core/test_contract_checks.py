"""The passive checks' covariance rule gives np.allclose's and eigvalsh's verdicts."""

import numpy as np

from hristudy.core.testing import _psd


def _plain(cov: np.ndarray) -> str:
    scale = max(1.0, np.abs(cov).max())
    if not np.allclose(cov, np.swapaxes(cov, -1, -2), atol=1e-9 * scale):
        return "covariance is not symmetric"
    if np.linalg.eigvalsh(cov).min() < -1e-9 * scale:
        return "covariance is not positive semi-definite"
    return ""


def test_the_covariance_rule_equals_allclose_and_eigvalsh():
    rng = np.random.default_rng(7)
    verdicts = set()
    for i in range(3000):
        shape = [(4, 4), (3, 2, 2), (5, 4, 4)][i % 3]
        a = rng.normal(size=shape) * 10 ** rng.uniform(-6, 6)
        cov = a @ np.swapaxes(a, -1, -2)
        if i % 4 == 1:  # asymmetric by a relative 1e-14 .. 1e-2
            cov = cov + rng.normal(size=shape) * 10 ** rng.uniform(-14, -2) * np.abs(cov).max()
        if i % 4 == 2:  # shifted down: indefinite by a relative 1e-12 .. 1
            cov = cov - np.eye(shape[-1]) * 10 ** rng.uniform(-12, 0) * np.abs(cov).max()
        assert _psd(cov, shape[-1]) == _plain(cov)
        verdicts.add(_plain(cov))
    assert len(verdicts) == 3  # every verdict was met
    assert _psd(np.full((2, 2), np.nan), 2).startswith("covariance must be a finite array")
