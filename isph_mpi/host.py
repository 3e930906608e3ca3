"""Where a run or a benchmark ran: the code's git hash and the machine (no MPI, no PETSc, so
that the serial ``validate`` driver can use it without initialising MPI)."""
from __future__ import annotations

import os
import platform
import subprocess
from pathlib import Path


def git_hash():
    """The checkout's HEAD, with ``-dirty`` when tracked files differ from it; ``unknown`` outside git."""
    try:
        root = Path(__file__).resolve().parent.parent
        out = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5)
        h = out.stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5).stdout.strip()
        return (h + ("-dirty" if dirty else "")) if h else "unknown"
    except Exception:
        return "unknown"


def machine():
    """Core count and processor model of this machine (for the JSON files and reports)."""
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cores": os.cpu_count(), "cpu_model": model}
