"""The SDK-backed `--camera gopro` tests (tests/gopro_sdk) run in their own venv, .venv-gopro (`make
setup-gopro`; `make test` builds it first): GoPro's SDK pins packaging, protobuf, rich and bleak below
what this venv has. This test runs that suite there and fails when it fails."""

from __future__ import annotations

import os
import re
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
GOPRO_PY = REPO / ".venv-gopro" / "bin" / "python"
# tests/gopro_sdk holds at least this many tests (a collection that silently shrinks is a failure)
MIN_TESTS = 30


@pytest.mark.slow
def test_the_sdk_backed_gopro_suite_passes_in_its_own_venv():
    if not GOPRO_PY.exists():
        pytest.skip(f"{GOPRO_PY.relative_to(REPO)} not built: run `make setup-gopro` (`make test` does)")
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    r = subprocess.run(
        [str(GOPRO_PY), "-m", "pytest", "tests/gopro_sdk", "-q", "-n", "0", "-p", "no:cacheprovider"],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    tail = (r.stdout + r.stderr)[-6000:]
    assert r.returncode == 0, tail
    m = re.search(r"(\d+) passed", r.stdout)
    assert m and int(m.group(1)) >= MIN_TESTS, tail
    assert not re.search(r"\d+ (failed|error)", r.stdout), tail
