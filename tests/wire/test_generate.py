"""The committed bindings are exactly what ``python -m bridge.wire.generate`` writes."""

from __future__ import annotations

from pathlib import Path

import pytest

from bridge.wire import generate

pytest.importorskip("grpc_tools")

COMMITTED = Path(generate.__file__).parent / generate.PACKAGE


def _files(root: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(root.iterdir()) if p.is_file()}


def test_committed_bindings_are_current(tmp_path: Path) -> None:
    generate.generate(tmp_path)
    fresh, committed = _files(tmp_path / generate.PACKAGE), _files(COMMITTED)
    stale = sorted(n for n in fresh.keys() | committed.keys() if fresh.get(n) != committed.get(n))
    assert not stale, (
        f"bindings out of date ({', '.join(stale)}); run `{generate.COMMAND}` "
        f"(grpcio-tools {generate.generator_version()}) and commit bridge/wire/handtrack"
    )
    assert (tmp_path / "handtrack" / "__init__.py").read_bytes() == (
        COMMITTED.parent / "__init__.py"
    ).read_bytes()


def test_every_proto_has_bindings() -> None:
    for proto in generate.proto_files():
        assert (COMMITTED / f"{proto.stem}_pb2.py").exists(), proto


def test_imports_point_inside_the_package() -> None:
    text = (COMMITTED / "markers_pb2.py").read_text()
    assert "from bridge.wire.handtrack.v1 import pose_pb2" in text
    assert "\nfrom handtrack." not in text
    from bridge.wire.handtrack.v1 import markers_pb2, pose_pb2

    truth = markers_pb2.MarkerTruth(labels=[-1, 18], hand_sides=[pose_pb2.SIDE_RIGHT])
    back = markers_pb2.MarkerTruth.FromString(truth.SerializeToString())
    assert list(back.labels) == [-1, 18] and list(back.hand_sides) == [pose_pb2.SIDE_RIGHT]
