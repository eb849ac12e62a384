"""hairstudio: strand-level 3D hair from two to four photos (Zhang et al. 2017)."""

__version__ = "0.1.0"

import os as _os

# OpenMP first: it allows numba kernels from several threads (the GUI's worker and the
# main thread), and it avoids numba's warning about an old TBB on Debian.
_os.environ.setdefault("NUMBA_THREADING_LAYER_PRIORITY", "omp tbb workqueue")
