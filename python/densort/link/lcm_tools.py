"""Where the LCM tools are: the PyPI wheel ``lcm`` (1.5) ships liblcm,
lcm-gen and lcm-logger; densort builds against that and uses its tools.
Debian's LCM 1.3.1 is not used: its fragment reassembly has a wrapping bounds
check (a crafted datagram is a heap write) and its lcm-logger drops messages
above about 1 kHz (docs/engine.md)."""

from __future__ import annotations

import os
from pathlib import Path

from densort.errors import MissingFileError, RunError, WaitTimeout


def lcm_binary(name: str) -> str:
    """Path of an LCM tool (``lcm-logger``, ``lcm-gen``, ...) from the lcm wheel.
    Raises FileNotFoundError naming the fix."""
    try:
        import lcm
    except ImportError as e:  # pragma: no cover - the lcm extra is part of densort[all]
        raise MissingFileError(
            f"{name}: the Python package 'lcm' (>= 1.5) is not installed: pip install 'lcm>=1.5.3'"
        ) from e
    p = Path(lcm.__file__).resolve().parent.parent / "bin" / name
    if not (p.is_file() and os.access(p, os.X_OK)):
        raise MissingFileError(f"{name} not found in the lcm wheel at {p}")
    return str(p)


MARKER_CHANNEL = "DENSORT_LOG_MARKER"


def log_marker(url: str, logger, log_path, what: str, timeout: float = 10.0) -> None:
    """Publish a unique marker on `url` until lcm-logger (`logger`, a Popen writing
    `log_path` with ``--flush-interval 10``) has written it to its file: the event
    that it is subscribed (at start) or that everything sent before this call
    through the same group reached it (at stop). Re-sent every 0.1 s, since a
    datagram may be dropped. Raises RuntimeError if the logger exited,
    TimeoutError after `timeout` s."""
    import time
    import uuid

    import lcm

    log_path = Path(log_path)
    token = f"densort-{what}-{uuid.uuid4().hex}".encode()
    lc = lcm.LCM(url)
    deadline = time.monotonic() + timeout
    seen = 0  # bytes of the log already searched
    while True:
        lc.publish(MARKER_CHANNEL, token)
        for _ in range(20):
            if log_path.exists():
                start = max(0, seen - len(token))  # a token may straddle two reads
                with open(log_path, "rb") as f:
                    f.seek(start)
                    chunk = f.read()
                if token in chunk:
                    return
                seen = start + len(chunk)
            if logger.poll() is not None:
                err = logger.stderr.read() if logger.stderr else ""
                raise RunError(f"lcm-logger exited: {err}")
            if time.monotonic() > deadline:
                raise WaitTimeout(f"lcm-logger did not log the {what} marker within {timeout} s")
            time.sleep(0.005)  # the poll interval of the file, not a synchronisation


def start_logger(url: str, log_path, realtime: bool = False):
    """lcm-logger writing `log_path` from `url`; returns the Popen once it has
    logged a marker published after its start (so nothing after this call is
    missed). realtime: at SCHED_FIFO 70 (below the engine's 80) where permitted."""
    import shutil
    import subprocess

    cmd = [lcm_binary("lcm-logger"), "-q", "--flush-interval", "10", "--lcm-url", url, str(log_path)]
    if (
        realtime
        and shutil.which("chrt")
        and subprocess.run(["chrt", "-f", "70", "true"], capture_output=True).returncode == 0
    ):
        cmd = ["chrt", "-f", "70"] + cmd
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        log_marker(url, p, log_path, "start")
    except Exception:
        p.kill()
        p.wait()
        raise
    return p


def stop_logger(url: str, logger, log_path, timeout: float = 10.0) -> int:
    """Stop lcm-logger once it has logged a marker published now: every message
    sent before this call (by processes already stopped) reached it first."""
    import signal
    import subprocess

    if logger.poll() is None:
        log_marker(url, logger, log_path, "end", timeout)
        logger.send_signal(signal.SIGINT)
        try:
            logger.wait(timeout)
        except subprocess.TimeoutExpired:
            logger.kill()
            logger.wait()
    return logger.returncode
