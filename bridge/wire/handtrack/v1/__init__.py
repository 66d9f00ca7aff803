"""Generated protobuf bindings of proto/handtrack/v1 (``python -m bridge.wire.generate``); do not edit."""
