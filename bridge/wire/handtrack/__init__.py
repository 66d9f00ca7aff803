"""Generated protobuf bindings of proto/handtrack (``python -m bridge.wire.generate``); do not edit."""
