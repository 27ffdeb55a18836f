"""The toolkit's one cache root on disk.

Everything the toolkit keeps between runs (compiled C libraries, sampled kinematics,
fitted polynomial sets, finished sweep chunks) lives below one folder,
``$XDG_CACHE_HOME/inverse-motor-control`` (``~/.cache/inverse-motor-control`` when the
variable is unset), one subfolder per kind of entry.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["cache_root"]


def cache_root(kind: str | None = None) -> Path:
    """The cache folder, or its subfolder ``kind`` (for example ``"polynomials"``).

    The folder is not created; writers create it when they first store something.
    """
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    root = Path(base) / "inverse-motor-control"
    return root / kind if kind else root
