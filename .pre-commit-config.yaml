# The same checks as .ci/run, with the tools the dev install provides (pip install -e ".[dev]").
# Install once: pre-commit install
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: ruff check
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format --check
        entry: ruff format --check
        language: system
        types: [python]
      - id: typecheck
        name: mypy (python tools/typecheck.py)
        entry: python tools/typecheck.py
        language: system
        pass_filenames: false
        types: [python]
