import numpy as np
import pytest

from hte_sweep.cases import Grid
from hte_sweep.models import builtin_library

MODEL1 = "iso10068_2012_model1"
MODEL2 = "iso10068_2012_model2"
SEED = dict(models=(MODEL1, MODEL2), directions=("x", "y", "z"), frequency=[30.0], amplitude=[200.0],
            tool_mass=[5.0])


@pytest.fixture(scope="session")
def lib():
    return builtin_library()


@pytest.fixture(scope="session")
def seed_cases():
    return Grid(**SEED).cases()


def max_rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    mask = np.isfinite(b) & (b != 0)
    return float(np.max(np.abs(a[mask] - b[mask]) / np.abs(b[mask])))
