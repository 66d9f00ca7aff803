"""setup.py: a wheel carries the shipped models (an installed bridge finds them there)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

from setuptools.dist import Distribution

ROOT = Path(__file__).resolve().parents[1]


def _build_py(build_lib: Path, editable: bool = False):
    spec = importlib.util.spec_from_file_location("handbridge_setup", ROOT / "setup.py")
    setup_module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(setup_module)  # not __main__: defines the command, builds nothing
    cmd = setup_module.BuildPyWithModels(Distribution({"name": "probe", "packages": []}))
    cmd.build_lib = str(build_lib)
    cmd.editable_mode = editable
    cmd.ensure_finalized()
    cmd.run()


def test_a_wheel_carries_the_shipped_models_and_their_cards(tmp_path):
    _build_py(tmp_path)
    copied = sorted(p.name for p in (tmp_path / "bridge" / "models").iterdir())
    shipped = sorted(p.name for p in (ROOT / "models").iterdir()
                     if p.suffix in (".onnx", ".json") or p.name == "README.md")
    assert copied == shipped and {"rpa.onnx", "pca.onnx", "palmp.onnx"} <= set(copied)
    for name in copied:
        assert (tmp_path / "bridge" / "models" / name).read_bytes() == \
            (ROOT / "models" / name).read_bytes()


def test_an_editable_install_reads_them_in_place(tmp_path):
    _build_py(tmp_path, editable=True)
    assert not (tmp_path / "bridge" / "models").exists()
