# The checks .ci/run makes before the tests, on every commit:
#   .venv/bin/pip install -c constraints.txt -e '.[dev]' && .venv/bin/pre-commit install
# The hooks run the environment's own ruff and mypy (pinned by constraints.txt),
# so they need no download.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff
        entry: ruff check
        language: system
        types: [python]
      - id: mypy
        name: mypy
        entry: mypy
        language: system
        types: [python]
        pass_filenames: false
