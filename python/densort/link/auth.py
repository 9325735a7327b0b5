"""The shared key and the message authentication code of densort's links
(docs/engine.md, "Authentication and authority"); the same rules as the C++
side (densort/auth.hpp).

Key: 32 random bytes as 64 hex digits in a file only its owner may read
(mode 0600). Default place: ``$DENSORT_KEY_FILE``, else
``$XDG_CONFIG_HOME/densort/key``, else ``~/.config/densort/key``. The engine
creates it on first start; ``densort key new`` makes one by hand.

MAC: HMAC-SHA-256 (RFC 2104) over ``prefix + b"\\0" + data``, the prefix being
the LCM channel name, so a message is bound to its channel.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
import stat
from pathlib import Path
from typing import Optional, Union

from densort.errors import DensortError

KEY_BYTES = 32
MAC_BYTES = 32


class KeyFileError(DensortError, RuntimeError):
    """A key file is missing, malformed or too open."""


def default_key_path() -> Path:
    p = os.environ.get("DENSORT_KEY_FILE")
    if p:
        return Path(p)
    x = os.environ.get("XDG_CONFIG_HOME")
    if x:
        return Path(x) / "densort" / "key"
    return Path.home() / ".config" / "densort" / "key"


def load_key(path: Union[str, Path, None] = None) -> bytes:
    """Read a key file (64 hex digits). Raises KeyFileError naming the path and the fix."""
    path = Path(path) if path is not None else default_key_path()
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC)
    except FileNotFoundError:
        raise KeyFileError(
            f"key file {path}: not found. Start densort-engine once (it creates the key), "
            f"or run `densort key new`, or give the key's path (--key / DENSORT_KEY_FILE)"
        ) from None
    except OSError as e:
        raise KeyFileError(f"key file {path}: cannot open: {e.strerror}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise KeyFileError(f"key file {path}: not a regular file")
        if st.st_mode & 0o077:
            raise KeyFileError(
                f"key file {path}: readable or writable by group or others "
                f"(mode {st.st_mode & 0o777:03o}): chmod 600 {path}"
            )
        if st.st_uid != os.geteuid() and os.geteuid() != 0:
            raise KeyFileError(f"key file {path}: belongs to another user")
        text = os.read(fd, 80).decode("ascii", "replace").rstrip("\r\n")
    finally:
        os.close(fd)
    try:
        key = bytes.fromhex(text)
    except ValueError:
        key = b""
    if len(text) != 2 * KEY_BYTES or len(key) != KEY_BYTES:
        raise KeyFileError(f"key file {path}: expected 64 hex digits (densort key new)")
    return key


def create_key(path: Union[str, Path, None] = None) -> bytes:
    """A new random key file, mode 0600 (its folder 0700); never overwrites."""
    path = Path(path) if path is not None else default_key_path()
    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    key = secrets.token_bytes(KEY_BYTES)
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, 0o600)
    except FileExistsError:
        raise KeyFileError(f"key file {path}: exists already (remove it first to make a new key)") from None
    with os.fdopen(fd, "w") as f:
        os.fchmod(f.fileno(), 0o600)
        f.write(key.hex() + "\n")
    return key


def ensure_key(path: Union[str, Path, None] = None) -> bytes:
    """The key at `path` (default place), created first if there is none, as the engine does."""
    path = Path(path) if path is not None else default_key_path()
    try:
        return load_key(path)
    except KeyFileError:
        if path.exists() or path.is_symlink():
            raise
        return create_key(path)


def sign(key: bytes, prefix: str, data: bytes) -> bytes:
    """HMAC-SHA-256(key, prefix || 0x00 || data)."""
    return hmac.new(key, prefix.encode() + b"\0" + data, hashlib.sha256).digest()


def verify(key: bytes, prefix: str, data: bytes, mac: bytes) -> bool:
    return hmac.compare_digest(sign(key, prefix, data), bytes(mac))


def random_id() -> int:
    """A random 63-bit id > 0."""
    while True:
        v = secrets.randbits(63)
        if v:
            return v


def resolve_key(key: Union[bytes, str, Path, None], insecure: bool = False) -> Optional[bytes]:
    """A key given as bytes or a path, or the default file; None when insecure."""
    if insecure:
        return None
    if isinstance(key, (bytes, bytearray)):
        if len(key) != KEY_BYTES:
            raise KeyFileError(f"a key has {KEY_BYTES} bytes, not {len(key)}")
        return bytes(key)
    return load_key(key)
