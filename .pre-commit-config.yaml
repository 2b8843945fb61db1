# The checks CI runs besides the tests: `pre-commit install` runs them before every commit.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: ruff check --fix
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format
        entry: ruff format
        language: system
        types: [python]
      - id: mypy
        name: mypy (the whole package)
        entry: mypy
        language: system
        pass_filenames: false
        types: [python]
      - id: import-linter
        name: import contracts (three layers, one way; no simulator in controllers/)
        entry: lint-imports
        language: system
        pass_filenames: false
        types: [python]
