"""Deprecated: moved to densort.cli.demo (densort._compat); kept for one release."""

from densort._compat import moved

moved(__spec__.name, __name__ == "__main__")
