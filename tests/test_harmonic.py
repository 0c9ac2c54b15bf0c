import numpy as np
import pytest

from hte_sweep.engine.integrators.harmonic import mean_abs_product, mean_product, steady_phasors


@pytest.mark.parametrize("x, y", [(1.0 + 0j, 1.0 + 0j), (2 + 1j, -0.3 + 0.7j), (1j, 1.0 + 0j), (0.5 - 2j, 3 + 0.1j)])
def test_period_means_match_numerical_average(x, y):
    theta = np.linspace(0, 2 * np.pi, 200_001)[:-1]
    xs, ys = np.imag(x * np.exp(1j * theta)), np.imag(y * np.exp(1j * theta))
    assert mean_abs_product(np.array(x), np.array(y)) == pytest.approx(np.mean(np.abs(xs * ys)), rel=1e-9)
    assert mean_product(np.array(x), np.array(y)) == pytest.approx(np.mean(xs * ys), rel=1e-9, abs=1e-12)


def test_steady_phasors_solve_the_equations(lib):
    s = lib.system("iso10068_2012_model2", "y", 3.0)
    w = 2 * np.pi * 45.0
    u, v, a = steady_phasors(s.mass, s.damping, s.stiffness, s.force_point, w, 150.0)
    lhs = s.mass * a + s.damping @ v + s.stiffness @ u
    np.testing.assert_allclose(lhs, [0, 0, 150.0], atol=1e-9)
