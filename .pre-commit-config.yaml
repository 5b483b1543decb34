# ruff as the project pins it (pyproject.toml holds its settings); mypy needs the FEniCSx stack,
# so it runs there through ./in-env (the stack's mypy, over the files pyproject.toml names)
repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.17.7
    hooks:
      - id: ruff-check
        args: [--fix]
      - id: ruff-format
  - repo: local
    hooks:
      - id: mypy
        name: mypy (in the stack)
        entry: ./in-env mypy
        language: system
        files: ^hypoflow/(laws|homogeneous)/
        pass_filenames: false
