"""Run the code blocks of a Markdown page as a user would: one shell session.

Every fenced block of the page runs, in order, in ONE bash process started in a
fresh working folder (``.venv``, ``python`` and ``tools`` are links to the
repository's), so that ``source``, ``cd``, shell variables and background jobs
(``&``) carry from block to block as they do in a terminal:

- ``bash`` / ``sh`` blocks are typed into that shell, under ``set -eo pipefail``:
  any failing command ends the session and fails the test, naming the block.
- ``python`` blocks are saved to a file and run from that shell with the venv's
  Python (so they see its environment, e.g. an ``export``).
- A page may exempt blocks it cannot run here; the test names each and why.

Background jobs still running at the end get SIGINT (Ctrl-C) and are waited for;
anything left of the session's process group is then killed by its id.
"""

from __future__ import annotations

import os
import queue
import re
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import List

ROOT = Path(__file__).resolve().parents[2]
FENCE = re.compile(r"^```([^\n`]*)\n(.*?)^```\s*$", re.S | re.M)


@dataclass
class Block:
    lang: str  # bash | sh | python | text ...
    info: str  # the whole info string
    code: str
    line: int  # 1-based line of the opening fence

    def head(self) -> str:
        return self.code.strip().splitlines()[0] if self.code.strip() else ""


def blocks(md: str) -> List[Block]:
    out = []
    for m in FENCE.finditer(md):
        info = m.group(1).strip()
        out.append(Block(info.split()[0] if info else "", info, m.group(2), md[: m.start()].count("\n") + 1))
    return out


class Session:
    """One bash session in `workdir`; run(block) types it in and waits for its end."""

    MARK = "__densort_doc_block_done__"

    def __init__(self, workdir: Path, env=None):
        self.workdir = Path(workdir)
        self.workdir.mkdir(parents=True, exist_ok=True)
        for name in (".venv", "python", "tools"):
            link = self.workdir / name
            if not link.exists():
                link.symlink_to(ROOT / name)
        e = dict(os.environ if env is None else env)
        e.pop("BASH_ENV", None)
        self.p = subprocess.Popen(
            ["bash", "--noprofile", "--norc"],
            cwd=self.workdir,
            env=e,
            text=True,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            bufsize=1,
        )
        self.lines: queue.Queue[str] = queue.Queue()
        self.transcript: List[str] = []
        threading.Thread(target=self._read, daemon=True).start()
        self.n = 0

    def _read(self):
        for line in self.p.stdout:
            self.lines.put(line)
        self.lines.put(None)

    def _type(self, text: str):
        self.p.stdin.write(text if text.endswith("\n") else text + "\n")
        self.p.stdin.flush()

    def run(self, block: Block, timeout: float = 300.0) -> str:
        """Run one block; returns its output. AssertionError with the output on failure."""
        self.n += 1
        if block.lang == "python":
            f = self.workdir / f".doc_block_{self.n}.py"
            f.write_text(block.code)
            code = f"{sys.executable} {f.name}\n"
        else:
            code = block.code
        mark = f"{self.MARK} {self.n}"
        # -m: job control, as in a terminal: a background job gets its own process group and keeps
        # SIGINT (without it bash starts `&` jobs with SIGINT ignored, and `kill -INT $!` does nothing)
        self._type(f"set -meo pipefail\n{code}\necho {mark}\n")
        out = []
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            try:  # in slices: a background job may hold the output open after the shell ended
                line = self.lines.get(timeout=max(0.0, min(left, 0.5)))
            except queue.Empty:
                if self.p.poll() is not None:
                    line = None
                elif left > 0.5:
                    continue
                else:
                    raise AssertionError(
                        f"block at line {block.line} ({block.head()!r}) did not end within {timeout} s; "
                        f"output:\n{''.join(out)[-4000:]}"
                    ) from None
            if line is None:
                raise AssertionError(
                    f"block at line {block.line} ({block.head()!r}) failed (exit "
                    f"{self.p.wait()}); output:\n{''.join(out)[-4000:]}"
                )
            if line.strip() == mark:
                break
            out.append(line)
        text = "".join(out)
        self.transcript.append(f"--- block at line {block.line}\n{text}")
        return text

    def close(self, timeout: float = 20.0):
        """Ctrl-C (SIGINT) to every process still running in this session, as a user ends each
        terminal's job; wait for them; SIGKILL to any left. The session is the shell's
        (start_new_session): every process it started, in whatever process group, and
        nothing else."""
        try:
            if self.p.poll() is None:
                self._type("set +e\n")
        except (BrokenPipeError, OSError):
            pass
        sid = self.p.pid
        for pid in _session(sid):
            if pid != sid:
                _signal(pid, signal.SIGINT)
        deadline = time.monotonic() + timeout
        for pid in [p for p in _session(sid) if p != sid]:
            _wait_exit(pid, deadline - time.monotonic())
        try:
            self.p.stdin.close()
        except (BrokenPipeError, OSError):
            pass
        for pid in _session(sid):
            _signal(pid, signal.SIGKILL)
        self.p.wait()


def _session(sid: int) -> List[int]:
    """The pids whose session id is `sid` (/proc/PID/stat, field 6)."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if len(fields) > 3 and int(fields[3]) == sid and fields[0] != "Z":
            out.append(int(d.name))
    return out


def _wait_exit(pid: int, timeout: float) -> None:
    """Wait for the exit of a process that is not our child (a job of the shell),
    on the event itself: a pidfd becomes readable when the process exits."""
    import select

    try:
        fd = os.pidfd_open(pid)
    except (ProcessLookupError, OSError):
        return  # gone already
    try:
        select.select([fd], [], [], max(0.0, timeout))
    finally:
        os.close(fd)


def _signal(pid: int, sig) -> None:
    try:
        os.kill(pid, sig)
    except (ProcessLookupError, PermissionError):
        pass
