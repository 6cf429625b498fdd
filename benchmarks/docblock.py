"""Generated blocks in the docs pages: the machine line and the replace-between-markers write."""
from __future__ import annotations

import os
import platform
from pathlib import Path


def machine() -> str:
    """``"x86_64, 2 CPUs, Python 3.11.7"``: what the tables were measured on."""
    return f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}"


def write(doc: Path, begin: str, end: str, block: str, heading: str) -> None:
    """Put ``block`` (which starts with ``begin`` and ends with ``end``) in place of the
    text between the markers in ``doc``, or append it under ``## heading``."""
    text = Path(doc).read_text()
    if begin in text:
        pre, rest = text.split(begin, 1)
        text = pre + block + rest.split(end, 1)[1].lstrip("\n")
    else:
        text = text.rstrip("\n") + f"\n\n## {heading}\n\n" + block
    Path(doc).write_text(text)
