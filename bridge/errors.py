"""The exception root of handbridge and its subclasses (each carries the data that explains it)."""

from __future__ import annotations


class HandbridgeError(Exception):
    """Root of every error handbridge raises on purpose."""


class UnknownMarker(HandbridgeError, KeyError):
    """A marker name that the marker set does not define."""

    def __init__(self, name: str, known: tuple[str, ...]) -> None:
        self.name, self.known = name, known
        super().__init__(f"unknown marker {name!r}; the marker set has {', '.join(known)}")

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class MissingMarkers(HandbridgeError):
    """A recording lacks markers of the marker set."""

    def __init__(self, missing: list[str], path: str = "") -> None:
        self.missing, self.path = missing, path
        where = f" in {path}" if path else ""
        super().__init__(f"markers missing{where}: {', '.join(missing)}")


class RecordingError(HandbridgeError, ValueError):
    """A recording file that cannot be read (truncated, malformed, unknown format)."""


class TriadNotFound(HandbridgeError):
    """No back-of-hand triad among the points."""

    def __init__(self, n_points: int, template_mm: tuple[float, float, float], tol_mm: float):
        self.n_points, self.template_mm, self.tol_mm = n_points, template_mm, tol_mm
        super().__init__(
            f"no back-of-hand triad among {n_points} points (side lengths "
            f"{', '.join(f'{x:.1f}' for x in template_mm)} mm, tolerance {tol_mm:.1f} mm)"
        )


class InvalidFrame(HandbridgeError, ValueError):
    """A marker frame that cannot be labeled (wrong shape, too many points)."""


class ModelError(HandbridgeError):
    """A labeling model that is missing or does not fit the marker set."""


class MalformedFrame(HandbridgeError, ValueError):
    """Bytes from the wire that do not decode to a valid frame.

    reason: a short machine-readable tag (``"garbage"``, ``"schema_version"``, ``"unit"``,
    ``"points_length"``, ``"too_many_points"``, ``"marker_ids_length"``, ``"truth_length"``,
    ``"non_finite"``, ``"shape"``), for counters; the message says what was wrong.
    """

    def __init__(self, reason: str, message: str) -> None:
        self.reason = reason
        super().__init__(f"malformed frame ({reason}): {message}")


class InvalidPose(HandbridgeError, ValueError):
    """A hand pose that cannot go on the wire (wrong shape, NaN, unknown enum name)."""


class InvalidKey(HandbridgeError, ValueError):
    """A source or bridge id that cannot be a chunk of a Zenoh key expression."""


class ZenohConfigError(HandbridgeError, ValueError):
    """Zenoh flags or a Zenoh configuration file that cannot be applied."""


class SourceError(HandbridgeError):
    """A marker source that cannot start (missing package, no server, bad recording pair)."""


class CalibrationError(HandbridgeError, ValueError):
    """A hand calibration that cannot be estimated, or a file that does not fit the marker set."""


class IKInputError(HandbridgeError, ValueError):
    """Marker input the IK cannot take (wrong shape or dtype); missing markers are NaN, not this."""


class TrackerConfigError(HandbridgeError, ValueError):
    """Tracker or hand-splitting settings out of range (the message echoes the bad value)."""


class ServiceConfigError(HandbridgeError, ValueError):
    """A bridge settings file or flag that cannot be applied (unknown key, bad value)."""


class ClientError(HandbridgeError):
    """A pose-client call that cannot be answered (bad argument, no bridge answered, closed)."""


class IncompatibleSchema(ClientError):
    """The bridge speaks a newer wire schema version than this client reads."""
