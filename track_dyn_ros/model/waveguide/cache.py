"""The on-disk cache of free waves: one .npz per (matrices, frequencies, number of waves, solver
options), keyed by a hash of all of them, so a later run or a fit pays nothing for the waves."""
from __future__ import annotations

import hashlib
import os
import threading
from pathlib import Path

import numpy as np

from track_dyn_ros.model.waveguide.waves import WaveguideMatrices

CACHE_VERSION = "waves-v2"


def default_cache_dir() -> Path:
    """``$TRACK_DYN_CACHE`` or ``~/.cache/track_dyn_ros``."""
    env = os.environ.get("TRACK_DYN_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "track_dyn_ros"


def cache_path(cache: bool | str | Path | None, matrices: WaveguideMatrices, freqs: np.ndarray, nw: int,
               options: str = "") -> Path | None:
    """Where the waves of these inputs are cached: ``cache`` True is :func:`default_cache_dir`, a path
    that directory, False or None no cache (None returned)."""
    if cache is False or cache is None:
        return None
    directory = default_cache_dir() if cache is True else Path(cache)
    h = hashlib.sha256()
    h.update(CACHE_VERSION.encode())
    h.update(matrices.digest().encode())
    h.update(np.ascontiguousarray(freqs).tobytes())
    h.update(str(nw).encode())
    h.update(options.encode())
    return directory / f"waves-{h.hexdigest()[:24]}.npz"


def load_waves(path: Path | None) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(wavenumbers, modes, modal_norms) cached at ``path``, or None if there is none (or it is
    unreadable: the caller recomputes and overwrites it)."""
    if path is None or not path.exists():
        return None
    try:
        with np.load(path) as data:
            return data["wavenumbers"], data["modes"], data["modal_norms"]
    except (OSError, KeyError, ValueError):
        return None


def save_waves(path: Path | None, wavenumbers: np.ndarray, modes: np.ndarray, modal_norms: np.ndarray) -> None:
    """Cache the waves at ``path`` (written to a temporary file and renamed: concurrent writers and
    readers never see a partial file). No-op for None."""
    if path is None:
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.{threading.get_ident()}.tmp.npz")
    np.savez(tmp, wavenumbers=wavenumbers, modes=modes, modal_norms=modal_norms)
    os.replace(tmp, path)
