"""Where numba keeps the machine code of riimpii's ``@njit(cache=True)`` functions.

numba's default is a ``__pycache__`` folder beside the source, which for an installed
riimpii is inside ``site-packages/riimpii``: files pip does not know about, so
``pip uninstall`` leaves them behind as a package folder without modules that shadows
the next install. Every module that defines cached functions imports this one first,
and numba chooses a function's cache folder when its decorator runs, so all of them
cache in the folder :func:`configure` names:

- ``NUMBA_CACHE_DIR`` when it is set (numba's own variable: respected as given);
- otherwise the user cache folder ``platformdirs.user_cache_dir("riimpii")``, in its
  ``numba`` subfolder (``~/.cache/riimpii/numba`` on Linux);
- a private temporary folder, removed when the process exits, when the chosen folder
  cannot be written (a read-only home or install): compiled code is then not reused
  across processes, but nothing is written beside the package and nothing fails.

The folder is exported as ``NUMBA_CACHE_DIR`` so worker processes use it too, and
so numba keeps it when it re-reads its environment; it applies to every cached numba
function the process defines afterwards, riimpii's or not.
"""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile

import platformdirs

VARIABLE = "NUMBA_CACHE_DIR"


def writable(folder: str) -> bool:
    """Whether ``folder`` exists or can be made, and a file can be created in it."""
    try:
        os.makedirs(folder, exist_ok=True)
        tempfile.TemporaryFile(dir=folder).close()
    except OSError:
        return False
    return True


def default_folder() -> str:
    """The cache folder used when ``NUMBA_CACHE_DIR`` is not set."""
    return os.path.join(platformdirs.user_cache_dir("riimpii"), "numba")


def configure() -> str | None:
    """Point numba's cache at riimpii's folder (see the module docstring); return it.

    ``None`` when no folder at all can be written (not even a temporary one): numba's
    own fallbacks then apply.
    """
    folder = os.environ.get(VARIABLE) or default_folder()
    if not writable(folder):
        try:
            folder = tempfile.mkdtemp(prefix="riimpii-numba-")
        except OSError:
            return None
        atexit.register(shutil.rmtree, folder, ignore_errors=True)
    os.environ[VARIABLE] = folder
    from numba.core import config

    config.CACHE_DIR = folder
    return folder


CACHE_DIR = configure()
"""The folder this process caches compiled functions in (``None``: numba's default)."""
