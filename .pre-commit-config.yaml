# pre-commit install   (then the hooks run on every commit; pre-commit run --all-files runs them once)
repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.17.8  # the ruff of the dev extra
    hooks:
      - id: ruff-check
        args: [--fix]
      - id: ruff-format
  - repo: https://github.com/pre-commit/pre-commit-hooks
    rev: v6.0.0
    hooks:
      - id: check-yaml
      - id: end-of-file-fixer
      - id: trailing-whitespace
  - repo: local
    hooks:
      # The mypy of the environment, which has the package's dependencies and their types.
      - id: mypy
        name: mypy hte_sweep
        entry: mypy
        language: system
        types: [python]
        files: ^hte_sweep/
        pass_filenames: false  # the packages of [tool.mypy] in pyproject.toml, whole
