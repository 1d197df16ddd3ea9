# The same checks as `make lint`, before each commit: `pre-commit install` once (after
# `make setup`). Local hooks run the project's own venv tools (the versions pyproject's `dev`
# extra pins), so nothing is downloaded when a hook runs.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types_or: [python, pyi]
      - id: ruff-format
        name: ruff format --check
        entry: .venv/bin/ruff format --check --force-exclude
        language: system
        types_or: [python, pyi]
      - id: import-contracts
        name: import contracts (lint-imports)
        entry: .venv/bin/lint-imports
        language: system
        pass_filenames: false
        types: [python]
      - id: mypy
        name: mypy (strict on flightcore and mavlink_bridge, checked on the rest)
        entry: .venv/bin/python -m mypy
        language: system
        pass_filenames: false
        types: [python]
