"""bridge.cli: a subcommand whose optional extra is missing says what to install."""

from __future__ import annotations

import importlib

import pytest

from bridge import cli


def _missing(name: str) -> ModuleNotFoundError:
    return ModuleNotFoundError(f"No module named '{name}'", name=name)


def test_a_subcommand_that_cannot_import_names_its_extra_whatever_its_arguments(
        monkeypatch, capsys):
    real = importlib.import_module

    def without_torch(module, *args):
        if module == "bridge.train.train":
            raise _missing("torch")
        return real(module, *args)

    monkeypatch.setattr(cli.importlib, "import_module", without_torch)
    assert cli.main(["train", "--method", "pca", "--data", "somewhere"]) == 2
    err = capsys.readouterr().err
    assert "handbridge train: needs torch: pip install 'handbridge[train]'" in err


def test_an_extra_missing_while_the_subcommand_runs_names_it_too(monkeypatch, capsys):
    from bridge.evaluation import ik_eval

    def needs_matplotlib(args):
        raise _missing("matplotlib.pyplot")

    monkeypatch.setattr(ik_eval, "run", needs_matplotlib)
    assert cli.main(["eval-ik"]) == 2
    assert "needs matplotlib: pip install 'handbridge[plots]'" in capsys.readouterr().err


def test_a_missing_module_that_no_extra_brings_is_a_bug_and_raises(monkeypatch):
    from bridge.evaluation import ik_eval

    def broken(args):
        raise _missing("bridge.nothing_here")

    monkeypatch.setattr(ik_eval, "run", broken)
    with pytest.raises(ModuleNotFoundError):
        cli.main(["eval-ik"])
    assert cli.missing_extra(_missing("numpy")) is None
    assert cli.missing_extra(_missing("ezc3d")) == "needs ezc3d: pip install 'handbridge[c3d]'"


def test_other_subcommands_still_refuse_unknown_arguments(capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main(["eval-ik", "--no-such-flag"])
    assert exit_.value.code == 2
    assert "unrecognized arguments: --no-such-flag" in capsys.readouterr().err
