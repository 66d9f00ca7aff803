"""Where the shipped models are found (bridge.labeling.model)."""

from __future__ import annotations

from bridge.labeling.model import DEFAULT_MODELS, shipped_models


def test_an_installed_package_reads_its_own_models_and_a_checkout_its_models_folder(tmp_path):
    package = tmp_path / "site-packages" / "bridge"
    package.mkdir(parents=True)
    assert shipped_models(package) == tmp_path / "site-packages" / "models"  # a checkout
    (package / "models").mkdir()
    assert shipped_models(package) == package / "models"  # a wheel (setup.py put them there)


def test_this_checkout_finds_the_models_it_ships():
    assert (DEFAULT_MODELS / "palmp.onnx").is_file() and (DEFAULT_MODELS / "palmp.json").is_file()
