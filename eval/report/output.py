"""The output directory of a run: refused when it already holds one (unless overwritten) or cannot be written."""

from __future__ import annotations

import tempfile
from pathlib import Path

OUTPUT_FILES = ("results.json", "report.md", "report.html", "metrics.csv", "summary.csv")
"""Files whose presence marks a directory as holding a run (refused without ``overwrite``)."""


class OutputError(ValueError):
    """The output directory cannot be used: it holds a run already (and no overwrite), or it is not writable."""


def check_output(out: Path | str, overwrite: bool = False) -> Path:
    """``out`` as a Path, after checking it can take a run: created if missing, writable, and holding no run
    unless ``overwrite``. Nothing is written but an empty probe file, removed again.

    Raises:
        OutputError: with the reason, in one line.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputError(f"output {str(out)!r} exists and is not a directory")
    present = [name for name in OUTPUT_FILES if (out / name).exists()]
    if present and not overwrite:
        raise OutputError(f"output directory {str(out)!r} already holds a run ({present[0]}); pass --overwrite "
                          "or choose another --out")  # fmt: skip
    reason = write_probe(out)
    if reason is not None:
        raise OutputError(f"output directory {str(out)!r} is not writable: {reason}")
    return out


def write_probe(out: Path) -> str | None:
    """Create ``out`` if missing and write (then remove) an empty file in it; the OS's reason if that fails."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".write-probe-"):
            pass
    except OSError as error:
        return str(error.strerror or error)
    return None
