"""doxygen INPUT_FILTER for densort's public headers (tools/docs): a header opens with a plain
`//` comment that says its concept, which doxygen would not read as documentation. The filter
makes that leading comment the file's `/// @file` description; the rest passes unchanged."""

import sys


def main(path: str) -> None:
    from pathlib import Path

    lines = Path(path).read_text(encoding="utf-8").split("\n")
    i = 0
    while i < len(lines) and lines[i].startswith("//") and not lines[i].startswith("///"):
        lines[i] = "///" + lines[i][2:]
        i += 1
    head = ["/// @file"] if i else []
    sys.stdout.write("\n".join(head + lines))


if __name__ == "__main__":
    main(sys.argv[1])
