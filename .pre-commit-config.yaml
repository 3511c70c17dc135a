# `pre-commit install` once; then ruff formats and lints, mypy type-checks and import-linter
# checks the import contracts (pyproject.toml), every commit.
# Local hooks run the tools of the dev extra (`pip install -e ".[dev]"`): nothing is
# downloaded by pre-commit itself.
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
      - id: mypy
        name: mypy (mjdrive/)
        entry: mypy
        language: system
        pass_filenames: false
        files: ^mjdrive/
      - id: import-linter
        name: import-linter (pyproject.toml's contracts)
        entry: python .ci/lint_imports.py
        language: system
        pass_filenames: false
        files: ^(mjdrive|train)/.*\.py$|^pyproject\.toml$
