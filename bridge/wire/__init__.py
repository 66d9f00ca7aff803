"""The wire: generated protobuf bindings and numpy <-> message conversions.

- ``bridge.wire.handtrack.v1.{markers,pose,status}_pb2``: generated from ``proto/handtrack/v1``
  by ``python -m bridge.wire.generate`` (never edit them by hand).
- ``bridge.wire.convert``: ``encode_marker_frame`` / ``decode_marker_frame`` (mm, validated),
  ``encode_truth`` / ``decode_truth``, ``HandPoseOut`` + ``encode_pose_frame`` /
  ``decode_pose_frame`` (metres, no NaN on the wire), ``encode_status`` / ``decode_status``.
"""
