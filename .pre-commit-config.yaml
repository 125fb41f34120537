# The same checks as .ci/run, run on each commit: `pip install pre-commit && pre-commit install`.
# Local hooks use the tools of the project's own environment (pip install -e ".[dev]"),
# so the versions match CI and nothing is fetched at commit time.
repos:
  - repo: local
    hooks:
      - id: ruff-format
        name: ruff format
        entry: ruff format
        language: system
        types: [python]
      - id: ruff-check
        name: ruff check
        entry: ruff check --fix
        language: system
        types: [python]
      - id: import-linter
        name: import-linter (world -> estimators -> comparisons -> reports)
        entry: lint-imports
        language: system
        pass_filenames: false
        types: [python]
      - id: mypy
        name: mypy
        entry: .ci/typecheck
        language: system
        pass_filenames: false
        types: [python]
