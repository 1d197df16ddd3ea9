"""tests/gopro_sdk needs GoPro's SDK (open-gopro), which lives in its own venv (`make setup-gopro`,
.venv-gopro: its pins would downgrade the main one). Where the SDK is not installed those tests are
not collected; tests/capture/test_gopro_sdk_suite.py runs them in .venv-gopro from the main suite."""

from __future__ import annotations

import importlib.util

collect_ignore = [] if importlib.util.find_spec("open_gopro") else ["gopro_sdk"]
