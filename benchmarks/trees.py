"""Source trees for before/after benchmarks: a commit's packages extracted with `git archive`, and
one measurement run in a fresh interpreter whose imports come from a given tree."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent


def extract_commit(commit: str, dest: Path, packages: Sequence[str]) -> Path | None:
    """The `packages` of `commit` under dest (git archive | tar); None if git cannot give it."""
    try:
        archive = subprocess.run(
            ["git", "-C", str(ROOT), "archive", commit, *packages], check=True, capture_output=True
        ).stdout
        subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True, capture_output=True)
    except (OSError, subprocess.CalledProcessError):
        return None
    return dest


def run_json_child(
    tree: Path, code: str, args: Sequence[str], label: str, env: Mapping[str, str] | None = None
) -> dict[str, Any]:
    """Run `code` (printing one JSON object last) with `args` in a fresh interpreter importing
    from `tree`, one thread for numpy; its JSON. A failing child raises naming `label` and tree."""
    child_env = dict(os.environ, PYTHONPATH=str(tree), OMP_NUM_THREADS="1", **(env or {}))
    proc = subprocess.run(
        [sys.executable, "-c", code, *args],
        env=child_env,
        cwd=str(tree),
        capture_output=True,
        text=True,
        check=False,
    )
    if proc.returncode != 0:
        tail = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        raise RuntimeError(f"{label} in {tree}: {tail}")
    result: dict[str, Any] = json.loads(proc.stdout.strip().splitlines()[-1])
    return result
