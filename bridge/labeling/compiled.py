"""The labeler's compiled per-view arithmetic (``_view_kernel.cpp``, built by pip install).

``kernel`` is the extension module, or None where it was not built (a bare source tree, no
compiler): then image.py, projection.py, matching.py and triad.py run their numpy references,
with the same results (on C-ordered arrays, as the kernel reads them). The kernel is used
only for the dtypes the labeler passes (float64 points and frames, float32 network output);
anything else goes to numpy.
"""

from __future__ import annotations

from types import ModuleType

import numpy as np

kernel: ModuleType | None
try:
    from . import _view_kernel as kernel
except ImportError:  # built by pip install; absent in a bare source tree or without a compiler
    kernel = None


def backend() -> str:
    """Where the labeler's per-view arithmetic runs: "compiled" or "python" (numpy; the same
    labels, about 0.4 ms more a tracked hand's PalmP relabel on the development VM).
    """
    return "python" if kernel is None else "compiled"


def float64(*arrays: np.ndarray) -> bool:
    """Whether every array is float64 (the kernel's input; numpy keeps other dtypes' own)."""
    return all(getattr(a, "dtype", None) == np.float64 for a in arrays)
