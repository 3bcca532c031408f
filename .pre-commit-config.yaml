# pre-commit (https://pre-commit.com): `pre-commit install` runs on every commit the same style
# check as `make lint` and CI (.ci/run): ruff's lint and format check, from the project's .venv.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: .venv/bin/ruff check
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format --check
        entry: .venv/bin/ruff format --check
        language: system
        types: [python]
