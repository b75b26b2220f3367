"""drapesim: forming simulation of dry engineering fabrics (bi-axial NCF first).

The package is organised as the developers' architecture guide suggests:
``materials`` (constitutive laws), ``characterise`` (picture-frame data reduction),
``io`` (file readers and writers) and ``cli`` (the ``drapesim`` command).
"""

__version__ = "0.1.0"

from pathlib import Path as _Path  # noqa: E402

from drapesim import _numba_cache  # noqa: E402

# before any kernel module imports numba: compiled kernels per version of the sources
_numba_cache.configure(_Path(__file__).parent)

from drapesim.errors import InputError  # noqa: E402

__all__ = ["InputError", "__version__"]
