# densort's guard rails before a commit (pre-commit install, once): the same tools and versions
# as tools/test, from the repository's .venv (tools/setup) and Debian's clang-format-14, so that
# no hook fetches anything and a commit is checked as the suite checks it.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check (pyproject.toml [tool.ruff.lint])
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types_or: [python, pyi]
      - id: ruff-format
        name: ruff format --check (pyproject.toml [tool.ruff], 120 columns)
        entry: .venv/bin/ruff format --check --force-exclude
        language: system
        types_or: [python, pyi]
      - id: clang-format
        name: clang-format-14 (.clang-format, Google, 120 columns)
        entry: clang-format-14 --dry-run -Werror
        language: system
        types_or: [c++, c]
      - id: mypy
        name: mypy on the package (pyproject.toml [tool.mypy])
        entry: .venv/bin/mypy
        language: system
        types: [python]
        pass_filenames: false
