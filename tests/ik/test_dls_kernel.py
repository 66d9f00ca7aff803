"""The compiled IK iteration (bridge/ik/_dls_kernel.cpp): built, and the same as the Python one."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bridge.ik import Calibration, HandModel, IKSolver, solver
from bridge.ik.solver import IKConfig, compiled_backend_available
from bridge.ik.synthetic import synthetic_hand
from bridge.markerset import default_markerset
from tests.conftest import require_kernel

FIXTURES = Path(__file__).parents[1] / "fixtures"
USER4_CALIBRATION = Path(__file__).parents[2] / "bridge/data/han2018_user4_ik_calibration.json"

needs_kernel = pytest.mark.skipif(not compiled_backend_available(),
                                  reason="bridge.ik._dls_kernel not built")


def test_the_kernel_is_built_by_the_install():
    # pip install builds it (setup.py); without it the bridge misses its IK time budget
    require_kernel(compiled_backend_available(),
                   "bridge.ik._dls_kernel is missing: reinstall with a C++17 compiler (pip "
                   "install -e .); the IK runs in Python, about four times slower")


def _assert_same(a, b):
    assert a.ok == b.ok and a.reason == b.reason and a.iterations == b.iterations
    for name in ("joint_angles_rad", "wrist_position_m", "wrist_orientation_xyzw",
                 "openxr_positions_m", "openxr_orientations_xyzw", "marker_errors_mm",
                 "dip_tie_rad", "model_markers_mm"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-9,
                                   err_msg=name)
    assert a.residual_mm == pytest.approx(b.residual_mm, abs=1e-9)


@needs_kernel
@pytest.mark.parametrize("side", ["right", "left"])
def test_compiled_and_python_solves_agree_frame_by_frame(side):
    seq = synthetic_hand(Calibration.default(), np.random.default_rng(3), 120, side=side)
    compiled = IKSolver(seq.truth, IKConfig(backend="compiled"))
    python = IKSolver(seq.truth, IKConfig(backend="python"))
    assert (compiled.backend, python.backend) == ("compiled", "python")
    for i, x in enumerate(seq.markers_mm):
        warm = i % 40 != 0  # cold starts too
        _assert_same(compiled.solve(x, warm=warm), python.solve(x, warm=warm))


@needs_kernel
def test_they_agree_where_joints_sit_at_their_limits():
    case = np.load(FIXTURES / "han2018_user4_ik_limit_case.npz")
    model = HandModel.build(Calibration.load(USER4_CALIBRATION, default_markerset()))
    results = []
    for backend in ("compiled", "python"):
        solver = IKSolver(model, IKConfig(backend=backend))
        solver.seed(case["q_start"])
        results.append(solver.solve(case["markers_mm"], commit=False))
    _assert_same(*results)


@needs_kernel
def test_they_agree_on_failures_and_the_fallback_pose(default_model):
    compiled = IKSolver(default_model, IKConfig(backend="compiled"))
    python = IKSolver(default_model, IKConfig(backend="python"))
    x = np.full((len(default_model.markerset), 3), np.nan)
    _assert_same(compiled.solve(x), python.solve(x))


@needs_kernel
def test_the_kernel_refuses_inputs_of_the_wrong_shape(default_model):
    kernel = IKSolver(default_model, IKConfig(backend="compiled"))._kernel
    nv = kernel.nv
    ok = dict(obs=np.zeros((2, 3)), visible=[0, 1], normal=np.eye(nv),
              tie_ata=np.zeros((nv - 6, nv - 6)), tolerance=1e-3, w_af=0.0, max_it=3)
    q = np.zeros(kernel.nq)
    q[6] = 1.0
    kernel.iterate(q, **ok)
    with pytest.raises(ValueError, match="nq"):
        kernel.iterate(np.zeros(3), **ok)
    with pytest.raises(ValueError, match="obs"):
        kernel.iterate(q, **{**ok, "obs": np.zeros((3, 3))})
    with pytest.raises(ValueError, match="normal"):
        kernel.iterate(q, **{**ok, "normal": np.eye(3)})
    with pytest.raises(IndexError, match="out of range"):
        kernel.iterate(q, **{**ok, "visible": [0, 99]})
    with pytest.raises(IndexError, match="out of range"):
        kernel.positions([10_000])
    with pytest.raises(ValueError, match="no visible markers"):
        kernel.iterate(q, **{**ok, "obs": np.zeros((0, 3)), "visible": []})
    with pytest.raises(ValueError, match="max_it"):
        kernel.iterate(q, **{**ok, "max_it": -1})
    # a step that is not finite never counts as converged (as in the Python loop): all passes
    _, _, it = kernel.iterate(q, **{**ok, "obs": np.full((2, 3), np.nan)})
    assert it == ok["max_it"]


@needs_kernel
def test_they_agree_where_the_normal_equations_are_singular(default_model):
    # no damping, no soft terms, only the palm seen: the finger joints are unobserved, so the
    # normal matrix is singular and both take the least-squares (minimum norm) step
    config = dict(damping_m=0.0, dip_tie_m_per_rad=0.0, abduction_flexion_m_per_rad=0.0)
    seq = synthetic_hand(Calibration.default(), np.random.default_rng(4), 5, side="right",
                         scale_range=(1.0, 1.0), max_missing=0)
    x = seq.markers_mm[2].copy()
    palm = [k for k, m in enumerate(default_model.markerset.markers) if m.segment == "palm"]
    x[np.setdiff1d(np.arange(len(x)), palm)] = np.nan
    results = [IKSolver(seq.truth, IKConfig(backend=b, **config)).solve(x, warm=False)
               for b in ("compiled", "python")]
    _assert_same(*results)


@needs_kernel
def test_auto_falls_back_to_python_when_the_kernel_refuses_a_model(default_model, monkeypatch,
                                                                    caplog):
    class Refusing:
        def __init__(self, **kwargs):
            raise ValueError("unsupported joint type RUBX")

    monkeypatch.setattr(solver._dls_kernel, "DlsKernel", Refusing)
    assert IKSolver(default_model).backend == "python"
    assert "unsupported joint type" in caplog.text
    with pytest.raises(ValueError, match="unsupported joint type"):
        IKSolver(default_model, IKConfig(backend="compiled"))


def test_an_unknown_backend_is_refused():
    with pytest.raises(ValueError, match="backend"):
        IKConfig(backend="gpu")


def test_the_python_backend_needs_no_kernel(default_model):
    assert IKSolver(default_model, IKConfig(backend="python")).backend == "python"
