"""densort's version (the one of pyproject.toml), for the modules that record it in their output."""

__version__ = "0.1.0"
