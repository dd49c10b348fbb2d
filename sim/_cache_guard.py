"""Drop numba's on-disk cache of this package when any compiled source has changed.

numba keys a cached function on its own file only: after an edit of
``control.py`` or ``_gamma2.py`` the cached step of ``scheme.py`` would still
contain the old control law.  This guard hashes every source whose functions
are compiled together and removes the package's cache files when the hash
differs from the one recorded beside them.  Read-only installations are left
alone (their cache cannot be stale: nothing there is edited).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

COMPILED_SOURCES = ("_gamma2.py", "control.py", "controller.py", "scheme.py", "fastcycle.py", "fast.py", "brute.py")


def sources_digest(package_dir: Path) -> str:
    digest = hashlib.sha256()
    for name in COMPILED_SOURCES:
        digest.update((package_dir / name).read_bytes())
    return digest.hexdigest()


def refresh(package_dir: Path) -> None:
    cache_dir = package_dir / "__pycache__"
    stamp = cache_dir / "numba-sources.sha256"
    try:
        current = sources_digest(package_dir)
        if stamp.exists() and stamp.read_text().strip() == current:
            return
        if cache_dir.exists():
            for pattern in ("*.nbi", "*.nbc"):
                for path in cache_dir.glob(pattern):
                    path.unlink()
        cache_dir.mkdir(exist_ok=True)
        stamp.write_text(current + "\n")
    except OSError:
        pass
