"""Where files derived from a robot's asset files are kept (decimated viewer meshes, meshes
converted for MuJoCo): ``$XDG_CACHE_HOME/robust_centroidal/<kind>/`` (default ``~/.cache``),
one file per source file, named by its stem and a digest of what the derived file depends on:
the source's path, modification time and size, and the caller's version and settings."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Any


def derived_file(kind: str, source: str | Path, suffix: str, *key: Any) -> Path:
    """The cache path of the file of ``kind`` derived from ``source`` (``key``: the version of
    the derivation and its settings)."""
    source = Path(source)
    stat = source.stat()
    text = "|".join(map(str, (*key, source, stat.st_mtime_ns, stat.st_size)))
    root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    digest = hashlib.sha256(text.encode()).hexdigest()[:24]
    return root / "robust_centroidal" / kind / f"{source.stem}-{digest}{suffix}"
