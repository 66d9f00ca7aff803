"""bridge.train.quantize without the train extra: the pip install line, not a traceback."""

from __future__ import annotations

from bridge.train import quantize


def test_without_onnx_it_names_the_extra(monkeypatch, capsys, tmp_path):
    def needs_onnx(*args):
        raise ModuleNotFoundError("No module named 'onnx'", name="onnx")

    monkeypatch.setattr(quantize, "quantize_models", needs_onnx)
    assert quantize.main([str(tmp_path), str(tmp_path / "out")]) == 2
    assert "needs onnx: pip install 'handbridge[train]'" in capsys.readouterr().err
