import os
import tempfile

import numpy as np
import pytest

import densort

# the tiers and their guard: a test that starts a process must be marked so (tiers.py)
pytest_plugins = ["tiers", "pytester"]

# Every engine and client of the session shares one key, made for the session
# (mode 0600, in a private temporary folder): the tests run authenticated, as
# a user would (docs/engine.md). DENSORT_KEY_FILE is inherited by every
# engine, emulator and CLI process the tests start.
_KEY_DIR = tempfile.mkdtemp(prefix="densort-test-key-")
os.environ["DENSORT_KEY_FILE"] = os.path.join(_KEY_DIR, "key")
from densort.link import auth as _auth  # noqa: E402

_auth.create_key(os.environ["DENSORT_KEY_FILE"])


@pytest.fixture(scope="session")
def robot():
    """The VP6242's dynamics workspace (densort.Dynamics of densort.vp6242())."""
    return densort.Dynamics(densort.vp6242())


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
    from densort.link.client import EngineClient
    from engine_procs import URL

    c = EngineClient(URL, timeout=5.0)
    yield c
    c.close()
