"""The ``handbridge`` command and its subcommands.

Each subcommand lives in its own module, which defines ``add_arguments(parser)`` and
``run(args) -> int``; modules are imported only when their subcommand runs, so that
``handbridge serve`` never imports training or plotting code. A subcommand that needs an
optional extra which is not installed (``train``: torch, ``figures``: matplotlib, ...) exits 2
with the ``pip install`` line that adds it (``EXTRAS``), whatever its arguments.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

from . import __version__
from .errors import HandbridgeError

SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("bridge.demo", "publisher, bridge and a live terminal view on loopback"),
    "serve": ("bridge.service", "run the bridge: marker frames in, hand poses out"),
    "publish": ("bridge.publisher", "replay a recording (or NatNet) as unlabeled marker frames"),
    "bench": ("bridge.evaluation.pipeline_bench", "end-to-end benchmark on loopback"),
    "label": ("bridge.label_recording", "label recordings offline: labeled TRC and poses CSV"),
    "eval": ("bridge.evaluation.labeling_eval", "labeling accuracy and speed on recordings"),
    "eval-ik": ("bridge.evaluation.ik_eval", "inverse-kinematics accuracy and speed"),
    "calibrate": ("bridge.ik.calibration", "a user's hand calibration from labeled recordings"),
    "figures": ("bridge.evaluation.figures", "the README's labeling tables and plots"),
    "train": ("bridge.train.train", "train a labeling network (needs the 'train' extra)"),
    "export": ("bridge.train.export", "export a checkpoint to ONNX with its model card"),
}
EXTRAS: dict[str, str] = {"torch": "train", "onnx": "train", "matplotlib": "plots",
                          "ezc3d": "c3d", "natnet": "natnet"}
"""The optional extra (pyproject.toml) of each top-level module it brings."""


def add_zenoh_arguments(parser: argparse.ArgumentParser) -> None:
    """The Zenoh connection flags shared by every networked subcommand."""
    group = parser.add_argument_group("zenoh")
    group.add_argument("--mode", choices=["peer", "client"], help="zenoh session mode")
    group.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                       help="endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable)")
    group.add_argument("--listen", action="append", default=[], metavar="ENDPOINT",
                       help="endpoint to listen on (repeatable)")
    group.add_argument("--config", metavar="FILE", help="zenoh JSON5 configuration file")


def build_parser(argv: list[str]) -> argparse.ArgumentParser:
    """The top-level parser; only the subcommand named in argv imports its module."""
    parser = argparse.ArgumentParser(prog="handbridge", description=__doc__.splitlines()[0])
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    parser.add_argument("--version", action="version", version=f"handbridge {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module, help_text) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.set_defaults(_module=module)
        if name in argv[:2]:
            _add_module_arguments(p, module)
    return parser


def _add_module_arguments(parser: argparse.ArgumentParser, module: str) -> None:
    try:
        importlib.import_module(module).add_arguments(parser)
    except ImportError as exc:  # e.g. torch missing for `train` (main says so)
        parser.set_defaults(_import_error=exc)


def missing_extra(exc: ImportError) -> str | None:
    """What to install for a module an optional extra brings ("needs torch: pip install
    'handbridge[train]'"), or None when the missing module is not one of EXTRAS.
    """
    name = (exc.name or "").split(".")[0]
    if name not in EXTRAS:
        return None
    return f"needs {name}: pip install 'handbridge[{EXTRAS[name]}]'"


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``handbridge`` command."""
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser(argv)
    args, unknown = parser.parse_known_args(argv)
    error = getattr(args, "_import_error", None)
    if unknown and error is None:  # only a subcommand that could not load takes anything
        parser.error(f"unrecognized arguments: {' '.join(unknown)}")
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s %(name)s %(levelname)s %(message)s",
    )
    if error is not None:
        print(f"handbridge {args.command}: {missing_extra(error) or error}", file=sys.stderr)
        return 2
    try:
        return int(importlib.import_module(args._module).run(args) or 0)
    except HandbridgeError as exc:  # a clear message, not a traceback, for expected errors
        print(f"handbridge {args.command}: {exc}", file=sys.stderr)
        return 2
    except ImportError as exc:  # an optional extra a subcommand imports as it runs
        if (hint := missing_extra(exc)) is None:
            raise
        print(f"handbridge {args.command}: {hint}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
