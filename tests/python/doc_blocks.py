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
    lang: str      # bash | sh | python | text ...
    info: str      # the whole info string
    code: str
    line: int      # 1-based line of the opening fence

    def head(self) -> str:
        return self.code.strip().splitlines()[0] if self.code.strip() else ""


def blocks(md: str) -> List[Block]:
    out = []
    for m in FENCE.finditer(md):
        info = m.group(1).strip()
        out.append(Block(info.split()[0] if info else "", info, m.group(2), md[:m.start()].count("\n") + 1))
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
        self.p = subprocess.Popen(["bash", "--noprofile", "--norc"], cwd=self.workdir, env=e, text=True,
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                  start_new_session=True, bufsize=1)
        self.lines: "queue.Queue[str]" = queue.Queue()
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
        self._type(f"set -eo pipefail\n{code}\necho {mark}\n")
        out = []
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            try:
                line = self.lines.get(timeout=max(0.0, left))
            except queue.Empty:
                raise AssertionError(f"block at line {block.line} ({block.head()!r}) did not end within {timeout} s; "
                                     f"output:\n{''.join(out)[-4000:]}") from None
            if line is None:
                raise AssertionError(f"block at line {block.line} ({block.head()!r}) failed (exit "
                                     f"{self.p.wait()}); output:\n{''.join(out)[-4000:]}")
            if line.strip() == mark:
                break
            out.append(line)
        text = "".join(out)
        self.transcript.append(f"--- block at line {block.line}\n{text}")
        return text

    def close(self, timeout: float = 20.0):
        """Ctrl-C to the background jobs, wait for them, end the shell; kill what is left of its group."""
        try:
            if self.p.poll() is None:
                self._type("set +e; for j in $(jobs -p); do kill -INT $j; done; wait; exit 0\n")
                self.p.stdin.close()
                self.p.wait(timeout)
        except (subprocess.TimeoutExpired, BrokenPipeError, OSError):
            pass
        try:
            os.killpg(self.p.pid, signal.SIGKILL)   # the session's own group (start_new_session): nothing else
        except (ProcessLookupError, PermissionError):
            pass
        self.p.wait()
