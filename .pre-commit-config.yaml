# The checks of `make lint`, before each commit: `.venv/bin/pip install pre-commit` (or any
# pre-commit), then `pre-commit install`. Local hooks: they run the tools of the project's own
# venv (`make venv`), pinned in requirements.lock, so a commit is checked as `make lint` is.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: .venv/bin/python -m ruff check --force-exclude
        language: system
        types_or: [python]
      - id: ruff-format
        name: ruff format --check
        entry: .venv/bin/python -m ruff format --check --force-exclude
        language: system
        types_or: [python]
      - id: check-sizes
        name: module and function sizes (tools/check-sizes)
        entry: .venv/bin/python tools/check-sizes
        language: system
        pass_filenames: false
        always_run: true
      - id: mypy
        name: mypy (the [tool.mypy] files)
        entry: .venv/bin/python -m mypy
        language: system
        pass_filenames: false
        always_run: true
