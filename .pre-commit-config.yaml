# pre-commit hooks: the same checks as .ci/lint, with the same settings (pyproject.toml) and the tools of the
# project's environment (pip install -e '.[lint]'), so a commit and CI judge alike: `python` must be the
# project's (commit with .venv activated).
#   pip install pre-commit && pre-commit install      # then every `git commit` runs them
#   pre-commit run --all-files                         # or by hand
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check (E, F, I, B, UP)
        entry: python -m ruff check --force-exclude
        language: system
        types_or: [python, pyi, jupyter]
        require_serial: true
      - id: mypy
        name: mypy (the package)
        entry: python -m mypy
        language: system
        types: [python]
        pass_filenames: false   # mypy checks the files of [tool.mypy], whatever changed
        require_serial: true
