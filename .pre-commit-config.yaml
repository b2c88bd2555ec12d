# The checks of `make lint`, run by pre-commit (`pre-commit install` once, then on every
# commit) with the project's own tools from the active environment (`make install`).
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: python3 -m ruff check sim learner server tests
        language: system
        pass_filenames: false
        types_or: [python, pyi]
      - id: ruff-format
        name: ruff format --check
        entry: python3 -m ruff format --check .
        language: system
        pass_filenames: false
        types_or: [python, pyi]
      - id: mypy
        name: mypy
        entry: python3 -m mypy
        language: system
        pass_filenames: false
        types_or: [python, pyi]
