"""Where the LCM tools are: the PyPI wheel ``lcm`` (1.5) ships liblcm,
lcm-gen and lcm-logger; densort builds against that and uses its tools.
Debian's LCM 1.3.1 is not used: its fragment reassembly has a wrapping bounds
check (a crafted datagram is a heap write) and its lcm-logger drops messages
above about 1 kHz (docs/engine.md)."""
from __future__ import annotations

import os
from pathlib import Path


def lcm_binary(name: str) -> str:
    """Path of an LCM tool (``lcm-logger``, ``lcm-gen``, ...) from the lcm wheel.
    Raises FileNotFoundError naming the fix."""
    try:
        import lcm
    except ImportError as e:  # pragma: no cover - the lcm extra is part of densort[all]
        raise FileNotFoundError(f"{name}: the Python package 'lcm' (>= 1.5) is not installed: pip install 'lcm>=1.5.3'") from e
    p = Path(lcm.__file__).resolve().parent.parent / "bin" / name
    if not (p.is_file() and os.access(p, os.X_OK)):
        raise FileNotFoundError(f"{name} not found in the lcm wheel at {p}")
    return str(p)
