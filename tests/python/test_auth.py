"""The key file and the MAC (densort/auth.hpp, densort.auth): the C++ side and
Python's standard library agree, and key files that are too open, malformed or
not regular files are refused by both with a reason."""

import hashlib
import hmac
import os

import numpy as np
import pytest

from densort import _core
from densort.link import auth


def test_cpp_mac_equals_hmac_sha256_of_the_standard_library():
    rng = np.random.default_rng(4)
    for n in (0, 1, 63, 64, 65, 1000):
        key = rng.bytes(32)
        data = rng.bytes(n)
        for prefix in ("", "DENSORT_SETPOINT"):
            want = hmac.new(key, prefix.encode() + b"\0" + data, hashlib.sha256).digest()
            assert _core.auth_sign(key, prefix, data) == want
            assert auth.sign(key, prefix, data) == want
    # a flipped bit anywhere changes the MAC
    key, data = rng.bytes(32), rng.bytes(100)
    m = auth.sign(key, "C", data)
    assert not auth.verify(key, "C", bytes([data[0] ^ 1]) + data[1:], m)
    assert not auth.verify(key, "D", data, m)
    assert auth.verify(key, "C", data, m)


def test_key_files_are_created_private_and_read_by_both_sides(tmp_path):
    p = tmp_path / "sub" / "key"
    k = auth.create_key(p)
    assert len(k) == 32 and (p.stat().st_mode & 0o777) == 0o600
    assert (p.parent.stat().st_mode & 0o777) == 0o700
    assert auth.load_key(p) == k == _core.auth_load_key(str(p))
    with pytest.raises(auth.KeyFileError, match="exists already"):
        auth.create_key(p)


@pytest.mark.parametrize(
    "mode,text,match",
    [
        (0o644, None, "group or others"),
        (0o640, None, "group or others"),
        (0o600, "abc\n", "64 hex digits"),
        (0o600, "zz" * 32 + "\n", "64 hex digits"),
        (0o600, "", "64 hex digits"),
    ],
)
def test_bad_key_files_are_refused_by_both(tmp_path, mode, text, match):
    p = tmp_path / "key"
    p.write_text(text if text is not None else "ab" * 32 + "\n")
    os.chmod(p, mode)
    with pytest.raises(auth.KeyFileError, match=match):
        auth.load_key(p)
    with pytest.raises(RuntimeError, match=match):
        _core.auth_load_key(str(p))


def test_a_fifo_or_a_missing_key_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo, 0o600)
    with pytest.raises(auth.KeyFileError, match="regular file"):
        auth.load_key(fifo)
    with pytest.raises(RuntimeError, match="regular file"):
        _core.auth_load_key(str(fifo))
    with pytest.raises(auth.KeyFileError, match="densort key new"):
        auth.load_key(tmp_path / "missing")


def test_reason_codes_are_defined_once():
    from densort.control import reasons

    table = _core.reason_table()
    assert len({c for c, _, _ in table}) == len(table)  # no code twice
    assert {c: t for c, _, t in table} == reasons.REASONS
    assert reasons.CODES["following_error"] == 27 and reasons.CODES["unauthenticated"] == 14
