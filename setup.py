"""Builds the compiled kernels; everything else about the package is in pyproject.toml.

``bridge/ik/_dls_kernel.cpp`` is the IK solver's damped least-squares iteration written against
Pinocchio's C++ headers (header-only: nothing links to the pin wheel's libraries) and bound with
pybind11. The headers come from the build requirements: libpinocchio, cmeel-boost and
cmeel-eigen install them under ``cmeel.prefix/include`` (the kernel builds its own model, so
the headers' Pinocchio 4 need not be the runtime pin's version). The extension is optional:
without a C++17 compiler, pybind11 or the headers (a build without isolation) the package
still installs and the IK runs in Python, slower, with the same results (``bridge.ik.solver``;
``tests/ik/test_dls_kernel.py`` says when the kernel is missing).

``bridge/tracking/_shape_kernel.cpp`` is the tracker's arithmetic (the gated assignment, the
learnt shape's statistics and searches, the splitter's anchor distances) on plain arrays; it
needs only pybind11 and is optional the same way (``bridge.tracking.tracker``,
``tests/tracking/test_shape_kernel.py``). ``bridge/labeling/_view_kernel.cpp`` is the labeler's
per-view arithmetic (PalmP, PCA and view frames but for their eigenvectors, depth images,
distances to the predicted markers, the matching's costs and its obvious answers, the triad's
side errors, the hand's radius), the same way
(``bridge.labeling.compiled``, ``tests/labeling/test_view_kernel.py``).

A wheel also carries the shipped models: ``build_py`` copies ``models/`` (the ONNX files, their
cards, the README) into the package as ``bridge/models``, where an installed bridge finds them
(``bridge.labeling.model.shipped_models``); an editable install reads ``models/`` in place.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

MODELS = Path(__file__).resolve().parent / "models"
MODEL_FILES = ("*.onnx", "*.json", "README.md")

# the kernels reproduce numpy's and scipy's arithmetic to the bit, and numpy never fuses a
# multiply and an add: no FMA contraction (GCC's default in C++, Clang's within a statement,
# wherever the target has FMA: arm64, x86 with -march=native)
NUMPY_ARITHMETIC = [] if sys.platform == "win32" else ["-ffp-contract=off"]


def cmeel_include_dirs() -> list[str] | None:
    """The cmeel prefix's include dirs (Pinocchio, Boost; Eigen under eigen3) on sys.path."""
    for entry in sys.path:
        include = Path(entry) / "cmeel.prefix" / "include"
        if (include / "pinocchio").is_dir() and (include / "eigen3").is_dir():
            return [str(include), str(include / "eigen3")]
    return None


def kernel_extensions() -> list:
    """The kernels' extensions, or fewer (with a warning) when their build tools are missing."""
    try:
        from pybind11.setup_helpers import Pybind11Extension
    except ImportError:
        warnings.warn("pybind11 missing: the IK, shape and view kernels are not built (all "
                      "run in Python)", stacklevel=1)
        return []
    # the tracker's shape arithmetic needs nothing but pybind11
    shape = Pybind11Extension("bridge.tracking._shape_kernel",
                              ["bridge/tracking/_shape_kernel.cpp"], cxx_std=17, optional=True,
                              extra_compile_args=NUMPY_ARITHMETIC)
    # the labeler's per-view arithmetic, likewise
    view = Pybind11Extension("bridge.labeling._view_kernel",
                             ["bridge/labeling/_view_kernel.cpp"], cxx_std=17, optional=True,
                             extra_compile_args=NUMPY_ARITHMETIC)
    include = cmeel_include_dirs()
    if include is None:
        warnings.warn("Pinocchio / Eigen headers (build requirements libpinocchio, cmeel-eigen) "
                      "missing: the IK kernel is not built (the IK runs in Python)", stacklevel=1)
        return [shape, view]
    return [shape, view, Pybind11Extension(
        "bridge.ik._dls_kernel",
        ["bridge/ik/_dls_kernel.cpp"],
        include_dirs=include,
        # the definitions Pinocchio's CMake target pinocchio::pinocchio_headers sets
        define_macros=[("BOOST_MPL_LIMIT_LIST_SIZE", "30"), ("BOOST_MPL_LIMIT_VECTOR_SIZE", "30"),
                       ("BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", None),
                       ("BOOST_FUSION_INVOKE_MAX_ARITY", "12")],
        cxx_std=17,
        optional=True,
        extra_compile_args=NUMPY_ARITHMETIC,
    )]


class BuildPyWithModels(build_py):
    """build_py, and the shipped models copied into the built package as bridge/models."""

    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):  # the checkout's models/ is read in place
            return
        target = Path(self.build_lib) / "bridge" / "models"
        self.mkpath(str(target))
        for pattern in MODEL_FILES:
            for path in sorted(MODELS.glob(pattern)):
                self.copy_file(str(path), str(target / path.name))


if __name__ == "__main__":  # as the build backend runs it; tests import BuildPyWithModels
    setup(ext_modules=kernel_extensions(), cmdclass={"build_py": BuildPyWithModels})
