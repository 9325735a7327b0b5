import numpy as np
import pytest

import densort


@pytest.fixture(scope="session")
def robot():
    return densort.vp6242()


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture
def procs():
    """Engine, emulator and logger processes, stopped after the test (engine_procs.py)."""
    from engine_procs import Procs
    p = Procs()
    yield p
    p.close()


@pytest.fixture
def client():
    """An EngineClient on the tests' LCM URL (inside tools/netns-run)."""
    from densort.client import EngineClient
    from engine_procs import URL
    c = EngineClient(URL, timeout=5.0)
    yield c
    c.close()
