"""Regenerate the protobuf bindings: ``python -m bridge.wire.generate [OUT_DIR]``.

Runs the protoc bundled with grpcio-tools (``grpc_tools.protoc``, the ``dev`` extra) on
``proto/handtrack/v1/*.proto`` and writes ``<OUT_DIR>/handtrack/v1/<name>_pb2.py`` and ``.pyi``
(OUT_DIR defaults to ``bridge/wire``). protoc writes imports between the files as
``from handtrack.v1 import pose_pb2``; they are rewritten to ``bridge.wire.handtrack.v1`` so the
bindings import as a subpackage of handbridge. The output depends only on the .proto files and
the protoc version, so ``tests/wire/test_generate.py`` can check the committed files are current.
"""

from __future__ import annotations

import re
import sys
import tempfile
from pathlib import Path

PROTO_ROOT = Path(__file__).resolve().parents[2] / "proto"
PACKAGE = "handtrack/v1"
IMPORT_PREFIX = "bridge.wire."
DEFAULT_OUT = Path(__file__).resolve().parent
COMMAND = "python -m bridge.wire.generate"

_INIT = '"""Generated protobuf bindings of proto/{pkg} (``{cmd}``); do not edit."""\n'
# protoc's spellings of a sibling import and of a module's own name
_IMPORT = re.compile(r"^from handtrack\.v1 import ", re.MULTILINE)
_MODULE_NAME = re.compile(r"'handtrack\.v1\.(\w+_pb2)'")


class GenerateError(RuntimeError):
    """protoc is missing or failed."""


def generator_version() -> str:
    """The grpcio-tools version whose bundled protoc writes the bindings, e.g. ``1.86.0``."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("grpcio-tools")
    except PackageNotFoundError:
        return "missing"


def _protoc(args: list[str]) -> None:
    try:
        from grpc_tools import protoc
    except ImportError:
        raise GenerateError(
            "grpcio-tools is missing: pip install 'handbridge[dev]' (or grpcio-tools)"
        ) from None
    include = str(Path(protoc.__file__).parent / "_proto")
    code = protoc.main(["protoc", f"-I{PROTO_ROOT}", f"-I{include}", *args])
    if code != 0:
        raise GenerateError(f"protoc {' '.join(args)} failed with exit code {code}")


def _fix(text: str) -> str:
    text = _IMPORT.sub(f"from {IMPORT_PREFIX}handtrack.v1 import ", text)
    return _MODULE_NAME.sub(rf"'{IMPORT_PREFIX}handtrack.v1.\1'", text)


def proto_files() -> list[Path]:
    """The .proto files of the wire, sorted."""
    return sorted((PROTO_ROOT / PACKAGE).glob("*.proto"))


def generate(out_dir: Path = DEFAULT_OUT) -> list[Path]:
    """Write the bindings under ``out_dir/handtrack/v1``; returns the files written."""
    protos = proto_files()
    if not protos:
        raise GenerateError(f"no .proto files under {PROTO_ROOT / PACKAGE}")
    with tempfile.TemporaryDirectory() as tmp:
        names = [str(p.relative_to(PROTO_ROOT)) for p in protos]
        _protoc([f"--python_out={tmp}", f"--pyi_out={tmp}", *names])
        written = []
        dest = Path(out_dir) / PACKAGE
        if dest.exists():
            for old in dest.glob("*_pb2.py*"):
                old.unlink()
        dest.mkdir(parents=True, exist_ok=True)
        for d, pkg in ((dest.parent, "handtrack"), (dest, PACKAGE)):
            init = d / "__init__.py"
            init.write_text(_INIT.format(pkg=pkg, cmd=COMMAND))
            written.append(init)
        for src in sorted((Path(tmp) / PACKAGE).iterdir()):
            target = dest / src.name
            target.write_text(_fix(src.read_text()))
            written.append(target)
    return written


def main(argv: list[str] | None = None) -> int:
    """Command line: optional output folder (default ``bridge/wire``)."""
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0]) if argv else DEFAULT_OUT
    try:
        files = generate(out)
    except GenerateError as exc:
        print(f"generate: {exc}", file=sys.stderr)
        return 2
    print(f"grpcio-tools {generator_version()}: wrote {len(files)} files under {out / PACKAGE}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
