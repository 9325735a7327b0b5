import numpy as np
import pytest

import densort


@pytest.fixture(scope="session")
def robot():
    return densort.vp6242()


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
