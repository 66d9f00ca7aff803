"""Per-user hand calibration: palm geometry, segment vectors and marker offsets, to and from a file.

Everything is stored in metres in the canonical right-hand frames of the model (a left hand is
mirrored x -> -x before estimation, see ``bridge.ik``):

- the **palm frame** (the wrist): origin at the estimated wrist centre, +Y dorsal, -Z towards the
  fingers (along the middle metacarpal), X = Y x Z (towards the little finger on a right hand);
- each **chain** (thumb, index..pinky) starts at its base joint centre (thumb CMC, finger MCP)
  ``chain_origins_m[c]`` in the palm frame, with the rest orientation ``chain_rotations[c]``;
- each **segment** (``thumb_metacarpal``, ``index_proximal``, ...) has a vector ``bones_m[s]``
  from its proximal joint centre to its distal one (or to the fingertip), in its own frame;
- each **marker** sits at ``marker_offsets_m[name]`` in the frame of the segment it is modelled
  on: the marker set's segment, except where ``marker_segments`` says otherwise (the markers
  over the finger MCPs and the thumb CMC ride the segment distal of their joint, see
  ``JOINT_MARKERS_FOLLOW_CHILD``).

``Calibration.estimate`` fits these to labeled frames in two steps. First a start: by default
the population template (``Calibration.default()``) scaled to the user (distance ratios, then
the scale with the smallest IK residual) and placed on the user's triad; with
``template=None`` a direct anthropometric estimate instead (palm markers as medians in the
triad frame, segment lengths from robust percentiles of inter-marker distances, finger rest
frames along the palm axes, dorsal joint-to-marker offsets and the middle/distal split from
hand-length ratios [Buchholz]), which is how the template itself is made. Then a refinement
that alternates IK on a subset of the frames with one linear least-squares fit of every
segment vector, chain origin and marker offset (marker positions are linear in them once the
joint rotations are fixed), regularised towards the start.

[Buchholz] Buchholz B., Armstrong T.J., Goldstein S.A., "Anthropometric data for describing the
kinematics of the human hand", Ergonomics 35(3):607-619, 1992 (segment lengths as fractions
of hand length).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from functools import cache
from importlib import resources
from pathlib import Path

import numpy as np

from ..errors import CalibrationError
from ..markerset import MarkerSet, default_markerset
from .geometry import frame_from_points, mirror_points, rigid_fit, rotation_about
from .joints import FINGERS

FORMAT = "handbridge.ik.calibration"
VERSION = 1
CHAINS: tuple[str, ...] = ("thumb", *FINGERS)
SEGMENTS: dict[str, tuple[str, str, str]] = {
    "thumb": ("thumb_metacarpal", "thumb_proximal", "thumb_distal"),
    **{f: (f"{f}_proximal", f"{f}_middle", f"{f}_distal") for f in FINGERS},
}
"""The three segments of each chain, proximal to distal (the last one ends at the tip)."""

BUCHHOLZ_RATIOS: dict[str, tuple[float, float, float, float]] = {
    "thumb": (0.0, 0.251, 0.196, 0.158),
    "index": (0.374, 0.245, 0.143, 0.097),
    "middle": (0.373, 0.266, 0.170, 0.108),
    "ring": (0.336, 0.244, 0.165, 0.107),
    "pinky": (0.295, 0.204, 0.117, 0.093),
}
"""Metacarpal, proximal, middle, distal lengths / hand length [Buchholz] (thumb: MC, PP, DP)."""

# Dorsal distance from a joint centre to the centre of the marker over it, / hand length:
# half the finger thickness at the joint plus glove and marker radius (about 14, 11, 8.5 mm
# for a 190 mm hand). The refinement corrects them per user.
_H_MCP, _H_PIP, _H_TIP = 0.075, 0.06, 0.045
_MIN_FRAMES = 10
JOINT_MARKERS_FOLLOW_CHILD = True
"""Attach the markers over the thumb CMC and the finger MCPs to the segment distal of the
joint (the skin over a knuckle rolls with the distal bone) instead of the palm."""
_HAND_LENGTH_RANGE_M = (0.06, 0.35)


def thumb_rest_rotation() -> np.ndarray:
    """Rest orientation (3, 3) of the thumb chain in the palm frame (a population estimate).

    The metacarpal points distally, about 40 degrees radial and 30 degrees palmar of the middle
    metacarpal, and the thumb is pronated so that its nail faces radially and a little dorsally
    (Kapandji 2007, vol. 1; Hollister et al., J. Orthop. Res. 10(3):454-460, 1992), then
    turned by ``THUMB_CMC_REST_DEG`` (flexion, abduction) so that the median CMC angles of
    han2018 Users 1-3 are about 0. The same rotation is used for every user, so that thumb
    angles compare across calibrations.
    """
    a, b = np.radians(40.0), np.radians(30.0)
    distal = np.array([-np.sin(a) * np.cos(b), -np.sin(b), -np.cos(a) * np.cos(b)])
    z = -distal
    y_ref = np.array([-1.0, 0.4, 0.0])
    y = y_ref - (y_ref @ z) * z
    y /= np.linalg.norm(y)
    base = np.stack([np.cross(y, z), y, z], axis=1)
    flex, abd = np.radians(THUMB_CMC_REST_DEG)
    return base @ rotation_about(np.array([-1.0, 0, 0]), flex) @ rotation_about(
        np.array([0, 1.0, 0]), abd)


THUMB_CMC_REST_DEG = (8.0, -17.0)
"""Median thumb CMC (flexion, abduction) on han2018 Users 1-3 before centring, degrees."""
THUMB_MCP_REST_ABDUCTION_DEG = -20.0
"""Fixed abduction of the thumb proximal phalanx at rest relative to the metacarpal, degrees
(median of han2018 Users 1-3 with a straight rest); part of the thumb MCP joint placement."""


def _as_vec(v: object, what: str) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64)
    if a.shape != (3,) or not np.isfinite(a).all():
        raise CalibrationError(f"{what} must be 3 finite numbers, got {v!r}")
    return a


def _as_rot(v: object, what: str) -> np.ndarray:
    r = np.asarray(v, dtype=np.float64)
    if r.shape != (3, 3) or not np.isfinite(r).all():
        raise CalibrationError(f"{what} must be a finite 3x3 matrix, got {v!r}")
    if np.abs(r.T @ r - np.eye(3)).max() > 1e-6 or np.linalg.det(r) < 0:
        raise CalibrationError(f"{what} is not a rotation matrix: {r.tolist()}")
    return r


@dataclass(frozen=True, eq=False)
class Calibration:
    """The geometry of one user's hand and glove, metres, canonical right-hand frames."""

    markerset_name: str
    marker_names: tuple[str, ...]
    chain_origins_m: dict[str, np.ndarray]
    chain_rotations: dict[str, np.ndarray]
    bones_m: dict[str, np.ndarray]
    marker_offsets_m: dict[str, np.ndarray]
    marker_segments: dict[str, str] = field(default_factory=dict)
    """Model segment each marker is attached to, where it differs from the marker set's."""
    side: str | None = None
    """The hand it was estimated on ("left"/"right"), None for the population default."""
    source: str = ""
    info: dict[str, float] = field(default_factory=dict)
    """Diagnostics of the estimate (frames used, refinement residual in mm)."""

    def __post_init__(self) -> None:
        if self.side not in (None, "left", "right"):
            raise CalibrationError(f"side must be 'left', 'right' or None, got {self.side!r}")
        for name, table, conv in (
            ("chain_origins_m", self.chain_origins_m, _as_vec),
            ("chain_rotations", self.chain_rotations, _as_rot),
        ):
            missing = [c for c in CHAINS if c not in table]
            if missing:
                raise CalibrationError(f"{name} lacks chains {missing}")
            object.__setattr__(self, name, {c: conv(table[c], f"{name}[{c}]") for c in CHAINS})
        segs = [s for c in CHAINS for s in SEGMENTS[c]]
        missing = [s for s in segs if s not in self.bones_m]
        if missing:
            raise CalibrationError(f"bones_m lacks segments {missing}")
        object.__setattr__(
            self, "bones_m", {s: _as_vec(self.bones_m[s], f"bones_m[{s}]") for s in segs})
        missing = [m for m in self.marker_names if m not in self.marker_offsets_m]
        if missing:
            raise CalibrationError(f"marker_offsets_m lacks markers {missing}")
        object.__setattr__(self, "marker_offsets_m", {
            m: _as_vec(self.marker_offsets_m[m], f"marker_offsets_m[{m}]")
            for m in self.marker_names})
        length = self.hand_length_m
        if not _HAND_LENGTH_RANGE_M[0] <= length <= _HAND_LENGTH_RANGE_M[1]:
            raise CalibrationError(
                f"implausible hand length {length * 1000:.0f} mm (wrist to middle fingertip); "
                f"expected {_HAND_LENGTH_RANGE_M[0] * 1000:.0f}-"
                f"{_HAND_LENGTH_RANGE_M[1] * 1000:.0f} mm")

    @property
    def hand_length_m(self) -> float:
        """Wrist centre to middle fingertip with the finger straight, metres."""
        finger = sum(np.linalg.norm(self.bones_m[s]) for s in SEGMENTS["middle"])
        return float(np.linalg.norm(self.chain_origins_m["middle"]) + finger)

    def check_markerset(self, markerset: MarkerSet) -> None:
        """Raise CalibrationError unless this calibration was made for this marker set."""
        if (markerset.name, markerset.names) != (self.markerset_name, self.marker_names):
            raise CalibrationError(
                f"calibration is for marker set {self.markerset_name!r} "
                f"({len(self.marker_names)} markers: {', '.join(self.marker_names)}), not "
                f"{markerset.name!r} ({len(markerset)} markers: {', '.join(markerset.names)})")

    # -- construction ----------------------------------------------------------------------
    @classmethod
    def default(cls, markerset: MarkerSet | None = None) -> Calibration:
        """The population calibration of the han19 glove, usable before any user calibration.

        Estimated with ``python -m bridge.ik.calibration`` on han2018 Users 1-3 (see
        docs/ik.md); stored in ``bridge/data/han19_ik_calibration.json``.
        """
        cal = _default_cached()
        if markerset is not None:
            cal.check_markerset(markerset)
        return cal

    @classmethod
    def estimate(
        cls,
        frames_mm: np.ndarray,
        markerset: MarkerSet | None = None,
        side: str = "right",
        *,
        template: Calibration | None | str = "default",
        refine: bool = True,
        refine_frames: int = 40,
        source: str = "",
    ) -> Calibration:
        """Estimate a calibration from labeled frames (F, M, 3), mm, tracker frame, NaN = missing.

        side: the hand the frames show; a left hand is mirrored x -> -x first.
        template: the starting geometry, scaled to the user's finger lengths and placed on
        the user's triad (default: ``Calibration.default()``); None starts from the
        anthropometric direct estimate instead (how the default itself is made). Then the
        refinement fits every translation to the frames. Raises CalibrationError when too
        few frames show the triad and the palm markers, when a chain is never seen, or when
        the result is not a plausible hand.
        """
        markerset = markerset or default_markerset()
        frames = np.asarray(frames_mm, dtype=np.float64)
        if frames.ndim != 3 or frames.shape[1:] != (len(markerset), 3):
            raise CalibrationError(
                f"frames must have shape (F, {len(markerset)}, 3) for marker set "
                f"{markerset.name!r}, got {frames.shape}")
        if side not in ("left", "right"):
            raise CalibrationError(f"side must be 'left' or 'right', got {side!r}")
        frames = np.where(np.isfinite(frames), frames, np.nan) * 1e-3
        if side == "left":
            frames = mirror_points(frames)
        if template == "default":
            template = cls.default(markerset)
        if template is None:
            cal = _direct_estimate(frames, markerset, side, source)
        else:
            template.check_markerset(markerset)
            cal = _template_estimate(frames, markerset, side, source, template)
        if refine:
            cal = _refine(cal, frames, markerset, refine_frames)
        return cal

    def scaled(self, factor: float) -> Calibration:
        """The same hand scaled by a factor about the wrist (for synthetic hands of other sizes)."""
        if not factor > 0:
            raise CalibrationError(f"scale factor must be positive, got {factor}")
        return replace(
            self,
            chain_origins_m={k: v * factor for k, v in self.chain_origins_m.items()},
            bones_m={k: v * factor for k, v in self.bones_m.items()},
            marker_offsets_m={k: v * factor for k, v in self.marker_offsets_m.items()},
            source=f"{self.source} scaled x{factor:.3f}".strip(),
        )

    # -- files -----------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """A JSON-ready dict (metres; rotations as row-major 3x3 lists)."""
        return {
            "format": FORMAT,
            "version": VERSION,
            "markerset": self.markerset_name,
            "marker_names": list(self.marker_names),
            "side": self.side,
            "source": self.source,
            "info": self.info,
            "chain_origins_m": {k: v.tolist() for k, v in self.chain_origins_m.items()},
            "chain_rotations": {k: v.tolist() for k, v in self.chain_rotations.items()},
            "bones_m": {k: v.tolist() for k, v in self.bones_m.items()},
            "marker_offsets_m": {k: v.tolist() for k, v in self.marker_offsets_m.items()},
            "marker_segments": dict(self.marker_segments),
        }

    @classmethod
    def from_dict(cls, data: dict, markerset: MarkerSet | None = None) -> Calibration:
        """Parse ``to_dict`` output; with a marker set, reject a calibration made for another."""
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise CalibrationError(f"not a handbridge IK calibration (format must be {FORMAT!r})")
        if data.get("version") != VERSION:
            raise CalibrationError(
                f"calibration version {data.get('version')!r}; this handbridge reads {VERSION}")
        known = {"format", "version", "markerset", "marker_names", "side", "source", "info",
                 "chain_origins_m", "chain_rotations", "bones_m", "marker_offsets_m",
                 "marker_segments"}
        unknown = sorted(set(data) - known)
        if unknown:
            raise CalibrationError(f"unknown keys in calibration: {unknown}")
        try:
            cal = cls(
                markerset_name=str(data["markerset"]),
                marker_names=tuple(data["marker_names"]),
                chain_origins_m=dict(data["chain_origins_m"]),
                chain_rotations=dict(data["chain_rotations"]),
                bones_m=dict(data["bones_m"]),
                marker_offsets_m=dict(data["marker_offsets_m"]),
                marker_segments=dict(data.get("marker_segments", {})),
                side=data.get("side"),
                source=str(data.get("source", "")),
                info=dict(data.get("info", {})),
            )
        except KeyError as exc:
            raise CalibrationError(f"calibration lacks the key {exc.args[0]!r}") from None
        if markerset is not None:
            cal.check_markerset(markerset)
        return cal

    def save(self, path: str | Path) -> None:
        """Write the calibration as JSON (a few kB)."""
        Path(path).write_text(json.dumps(self.to_dict(), indent=1) + "\n")

    @classmethod
    def load(cls, path: str | Path, markerset: MarkerSet | None = None) -> Calibration:
        """Read a calibration file; rejects one made for another marker set (default: han19)."""
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise CalibrationError(f"{path}: cannot read calibration: {exc}") from None
        try:
            return cls.from_dict(data, markerset or default_markerset())
        except CalibrationError as exc:
            raise CalibrationError(f"{path}: {exc}") from None


@cache
def _default_cached() -> Calibration:
    text = resources.files("bridge").joinpath("data/han19_ik_calibration.json").read_text()
    return Calibration.from_dict(json.loads(text))


# -- the template estimate -------------------------------------------------------------------
_SCALE_PAIRS = [("{f}_mcp", "{f}_pip", 10), ("{f}_pip", "{f}_tip", 90)]


def _template_estimate(frames: np.ndarray, ms: MarkerSet, side: str, source: str,
                       template: Calibration) -> Calibration:
    """The template scaled to the user's finger lengths and placed on the user's triad.

    Scale: the median over fingers of the ratio between the user's straight-finger marker
    distances (10th percentile of MCP-PIP, 90th of PIP-tip, as in the direct estimate) and
    the template's at the rest pose. Placement: the user's triad shape (medians in the triad
    frame) is rigidly fitted to the scaled template's triad, which fixes the palm frame.
    """
    from .hand_model import HandModel

    roles = _Roles(ms)
    a, b, c = roles.triad
    f = _frames_with_triad(frames, roles)
    rest = HandModel.build(template, side="right", markerset=ms)
    q0 = rest.configuration(np.eye(3), np.zeros(3), np.zeros(21))
    rest_mm = rest.marker_positions_mm(q0)
    ratios = []
    for g in FINGERS:
        for j0, j1, pct in _SCALE_PAIRS:
            i0, i1 = roles.at[j0.format(f=g)], roles.at[j1.format(f=g)]
            d = np.linalg.norm(f[:, i0] - f[:, i1], axis=1) * 1e3
            if np.isfinite(d).sum() >= _MIN_FRAMES:
                ratios.append(_percentile(d, pct, "") / np.linalg.norm(rest_mm[i0] - rest_mm[i1]))
    if len(ratios) < 3:
        raise CalibrationError("too few finger markers seen to scale the hand template")
    rot = frame_from_points(f[:, a], f[:, b], f[:, c])
    org = f[:, [a, b, c]].mean(axis=1)
    user_triad = np.median(np.einsum("fji,fmj->fmi", rot, f[:, [a, b, c]] - org[:, None]), axis=0)
    names = [ms.names[i] for i in (a, b, c)]

    def placed(scale: float) -> Calibration:
        cal = template.scaled(scale)
        tmpl_triad = np.array([cal.marker_offsets_m[n] for n in names])
        r, t, _ = rigid_fit(user_triad, tmpl_triad)
        offsets = dict(cal.marker_offsets_m)
        offsets.update({n: r @ p + t for n, p in zip(names, user_triad)})
        return replace(cal, marker_offsets_m=offsets, side=side, source=source)

    # the distance ratios give a first scale; the IK residual on a few frames settles it
    first = float(np.median(ratios))
    probe = f[np.linspace(0, len(f) - 1, min(15, len(f))).astype(int)] * 1e3
    grid = first * np.linspace(0.8, 1.2, 9)
    cost = [_residual(placed(g), probe, ms) for g in grid]
    i = int(np.argmin(cost))
    scale = float(grid[i])
    if 0 < i < len(grid) - 1:  # parabola through the best three
        c0, c1, c2 = cost[i - 1], cost[i], cost[i + 1]
        den = c0 - 2 * c1 + c2
        if den > 0:
            scale += 0.5 * (c0 - c2) / den * (grid[1] - grid[0])
    cal = placed(scale)
    return replace(cal, info={"frames": float(len(frames)), "triad_frames": float(len(f)),
                              "template_scale": scale})


def _residual(cal: Calibration, frames_mm: np.ndarray, ms: MarkerSet) -> float:
    """RMS IK residual (mm) of cold solves of frames (F, M, 3) mm with a calibration."""
    from .hand_model import HandModel
    from .solver import IKSolver

    solver = IKSolver(HandModel.build(cal, side="right", markerset=ms))
    res = [solver.solve(x, warm=False) for x in frames_mm]
    return float(np.sqrt(np.mean([r.residual_mm ** 2 if r.ok else 1e4 for r in res])))


# -- the direct estimate ---------------------------------------------------------------------
class _Roles:
    """Label indices by anatomical role (from each marker's ``joint``), checked once."""

    def __init__(self, ms: MarkerSet) -> None:
        by_joint = {m.joint: i for i, m in enumerate(ms.markers)}
        need = ["thumb_cmc", "thumb_mcp", "thumb_ip", "thumb_tip"]
        need += [f"{f}_{j}" for f in FINGERS for j in ("mcp", "pip", "tip")]
        missing = [j for j in need if j not in by_joint]
        if missing:
            raise CalibrationError(
                f"marker set {ms.name!r} has no markers over the joints {missing}; the hand "
                f"calibration needs one marker over each of {need}")
        self.at = by_joint
        self.triad = ms.triad_indices
        self.palm = [i for i, m in enumerate(ms.markers) if m.segment == "palm"]


def _percentile(values: np.ndarray, q: float, what: str) -> float:
    v = values[np.isfinite(values)]
    if len(v) < _MIN_FRAMES:
        raise CalibrationError(f"{what}: seen in {len(v)} frames, need at least {_MIN_FRAMES}")
    return float(np.percentile(v, q))


def _frames_with_triad(frames: np.ndarray, roles: _Roles) -> np.ndarray:
    """The frames (F, M, 3) whose back-of-hand triad is complete; CalibrationError if too few."""
    ok = np.isfinite(frames[:, list(roles.triad)]).all(axis=(1, 2))
    if ok.sum() < _MIN_FRAMES:
        raise CalibrationError(
            f"the back-of-hand triad is complete in {int(ok.sum())} of {len(frames)} frames; "
            f"calibration needs at least {_MIN_FRAMES}")
    return frames[ok]


def _direct_estimate(frames: np.ndarray, ms: MarkerSet, side: str, source: str) -> Calibration:
    """Closed-form estimate from frames (F, M, 3) in metres, already mirrored to a right hand."""
    roles = _Roles(ms)
    a, b, c = roles.triad
    f = _frames_with_triad(frames, roles)
    rot = frame_from_points(f[:, a], f[:, b], f[:, c])  # (F, 3, 3)
    org = f[:, [a, b, c]].mean(axis=1)
    local = np.einsum("fji,fmj->fmi", rot, f - org[:, None])  # markers in the triad frame
    palm_local = {}
    for i in roles.palm:
        seen = np.isfinite(local[:, i]).all(axis=1)
        if seen.sum() < _MIN_FRAMES:
            raise CalibrationError(
                f"palm marker {ms.names[i]} seen in {int(seen.sum())} frames with the triad, "
                f"need at least {_MIN_FRAMES}")
        palm_local[i] = np.median(local[seen, i], axis=0)
    at = roles.at

    def dist(i: int, j: int) -> np.ndarray:
        return np.linalg.norm(local[:, i] - local[:, j], axis=1)

    # hand length from the middle finger: MCP-PIP near its minimum (straight), PIP-tip near max
    l_prox = _percentile(dist(at["middle_mcp"], at["middle_pip"]), 10, "middle MCP-PIP")
    l_rest = _percentile(dist(at["middle_pip"], at["middle_tip"]), 90, "middle PIP-tip")
    hl = (l_prox + l_rest) / sum(BUCHHOLZ_RATIOS["middle"][1:])
    # palm axes (triad coordinates): X towards the little finger, Y dorsal, Z proximal
    mcp = {g: palm_local[at[f"{g}_mcp"]] for g in FINGERS}
    radial = mcp["index"] - mcp["pinky"]
    ex = -radial / np.linalg.norm(radial)
    distal = np.mean(list(mcp.values()), axis=0) - np.mean([palm_local[i] for i in roles.triad],
                                                            axis=0)
    distal -= (distal @ ex) * ex
    ez = -distal / np.linalg.norm(distal)
    ey = np.cross(ez, ex)
    r_tp = np.stack([ex, ey, ez], axis=1)  # palm axes in the triad frame
    mcp_centre3 = mcp["middle"] - _H_MCP * hl * ey
    wrist = mcp_centre3 + ez * BUCHHOLZ_RATIOS["middle"][0] * hl

    def to_palm(p: np.ndarray) -> np.ndarray:
        return (p - wrist) @ r_tp  # == r_tp.T @ (p - wrist) for each row

    offsets = {ms.names[i]: to_palm(palm_local[i]) for i in roles.palm}
    origins, rotations, bones = {}, {}, {}
    for g in FINGERS:
        i_m, i_p, i_t = at[f"{g}_mcp"], at[f"{g}_pip"], at[f"{g}_tip"]
        l_p = _percentile(dist(i_m, i_p), 10, f"{g} MCP-PIP")
        l_mt = _percentile(dist(i_p, i_t), 90, f"{g} PIP-tip")
        _, r_mid, r_dist = BUCHHOLZ_RATIOS[g][1:]
        l_m, l_d = l_mt * r_mid / (r_mid + r_dist), l_mt * r_dist / (r_mid + r_dist)
        rot_f = np.eye(3)  # rest frame = palm axes: abduction about the palm normal
        origins[g] = offsets[ms.names[i_m]] - _H_MCP * hl * rot_f[:, 1]
        rotations[g] = rot_f
        prox, mid, dist_ = SEGMENTS[g]
        bones[prox], bones[mid] = np.array([0, 0, -l_p]), np.array([0, 0, -l_m])
        bones[dist_] = np.array([0, 0, -l_d])
        offsets[ms.names[i_p]] = np.array([0, _H_PIP * hl, -l_p])
        offsets[ms.names[i_t]] = np.array([0, _H_TIP * hl, -l_d])
    # thumb: population rest rotation, lengths from the markers
    rot_t = thumb_rest_rotation()
    i_c, i_m, i_i, i_t = (at[f"thumb_{j}"] for j in ("cmc", "mcp", "ip", "tip"))
    l_mc = _percentile(dist(i_c, i_m), 50, "thumb CMC-MCP")
    l_pp = _percentile(dist(i_m, i_i), 10, "thumb MCP-IP")
    l_dp = _percentile(dist(i_i, i_t), 90, "thumb IP-tip")
    origins["thumb"] = offsets[ms.names[i_c]] - _H_PIP * hl * rot_t[:, 1]
    rotations["thumb"] = rot_t
    mc, pp, dp = SEGMENTS["thumb"]
    bones[mc], bones[pp], bones[dp] = (np.array([0, 0, -v]) for v in (l_mc, l_pp, l_dp))
    offsets[ms.names[i_m]] = np.array([0, _H_PIP * hl, -l_mc])
    offsets[ms.names[i_i]] = np.array([0, _H_PIP * hl, -l_pp])
    offsets[ms.names[i_t]] = np.array([0, _H_TIP * hl, -l_dp])
    attached = {}
    if JOINT_MARKERS_FOLLOW_CHILD:
        for chain, joint, child in [("thumb", "thumb_cmc", SEGMENTS["thumb"][0])] + [
                (g, f"{g}_mcp", SEGMENTS[g][0]) for g in FINGERS]:
            name = ms.names[at[joint]]
            offsets[name] = rotations[chain].T @ (offsets[name] - origins[chain])
            attached[name] = child
    return Calibration(
        markerset_name=ms.name, marker_names=ms.names, chain_origins_m=origins,
        chain_rotations=rotations, bones_m=bones, marker_offsets_m=offsets, side=side,
        marker_segments=attached,
        source=source, info={"frames": float(len(frames)), "triad_frames": float(len(f))},
    )


# -- refinement ------------------------------------------------------------------------------
def _refine(cal: Calibration, frames: np.ndarray, ms: MarkerSet, n_frames: int,
            rounds: int = 8, prior_mm: float = 10.0) -> Calibration:
    """Alternate IK on up to n_frames frames and a linear fit of all translations (see module)."""
    from .hand_model import HandModel
    from .solver import IKSolver

    usable = np.flatnonzero(np.isfinite(frames).all(axis=2).sum(axis=1) >= len(ms) - 3)
    if len(usable) < _MIN_FRAMES:
        return cal
    pick = usable[np.linspace(0, len(usable) - 1, min(n_frames, len(usable))).astype(int)]
    obs = frames[pick] * 1e3
    qs: list[np.ndarray | None] = [None] * len(obs)
    history = []
    start = cal
    for r in range(rounds + 1):
        solver = IKSolver(HandModel.build(cal, side="right"))
        rms = []
        for i, x in enumerate(obs):
            if qs[i] is not None:
                solver.seed(qs[i])
            rms.append(solver.solve(x, warm=qs[i] is not None).residual_mm)
            qs[i] = solver.q
        history.append(float(np.sqrt(np.mean(np.square(rms)))))
        if r == rounds:
            break
        # frames the IK fits badly (a finger in the wrong local minimum) would teach the fit
        # that wrong pose: only the well-fitted ones count
        good = np.asarray(rms) <= max(2.0 * float(np.median(rms)), 1.0)
        cal = _linear_fit(cal, solver.hand, [q for q, g in zip(qs, good) if g], obs[good] * 1e-3,
                          prior_mm * 1e-3, start)
    info = dict(cal.info, refine_frames=float(len(obs)), residual_before_mm=history[0],
                residual_after_mm=history[-1])
    return replace(cal, info=info)


def _linear_fit(cal: Calibration, model, qs: list[np.ndarray], obs: np.ndarray,
                prior_m: float, start: Calibration) -> Calibration:
    """Least-squares update of chain origins, segment vectors and non-palm marker offsets.

    With each frame's wrist pose and joint rotations fixed (from IK), a marker on segment s of
    chain c is p = p_wrist + R_palm o_c + sum_{s' before s} R_{s'} b_{s'} + R_s m: linear in
    o_c, the b_s' and m. Palm markers and wrist poses stay (they fix the gauge); each
    parameter is pulled towards its value in ``start`` (the calibration before the first
    round): a change of prior_m costs as much as 1 mm of marker error in every frame. Pulled
    towards the previous round instead, the directions the markers do not observe (a middle
    phalanx against its fingertip marker's offset) drifted by up to 80 mm over the rounds.
    """
    import pinocchio as pin

    names = cal.marker_names
    params: list[tuple[str, str]] = [("origin", c) for c in CHAINS]
    params += [("bone", s) for c in CHAINS for s in SEGMENTS[c][:2]]
    params += [("marker", n) for n in names if model.marker_segment[n] != "palm"]
    col = {p: 3 * i for i, p in enumerate(params)}
    n_unk = 3 * len(params)
    current = {("origin", c): start.chain_origins_m[c] for c in CHAINS}
    current.update({("bone", s): start.bones_m[s] for c in CHAINS for s in SEGMENTS[c][:2]})
    current.update({p: start.marker_offsets_m[p[1]] for p in params if p[0] == "marker"})
    w2 = len(qs) * (1e-3 / prior_m) ** 2  # prior_m of change costs 1 mm in every frame
    ata = np.eye(n_unk) * w2
    atb = w2 * np.concatenate([current[p] for p in params])
    data = model.model.createData()
    joint_id = {s: model.model.getJointId(j) for s, j in model.segment_joint.items()}
    for q, x in zip(qs, obs):
        pin.forwardKinematics(model.model, data, q)
        seg_rot = {s: data.oMi[j].rotation for s, j in joint_id.items()}
        wrist = data.oMi[joint_id["palm"]].translation
        for k, n in enumerate(names):
            seg = model.marker_segment[n]
            if seg == "palm" or not np.isfinite(x[k]).all():
                continue
            chain = model.segment_chain[seg]
            a = np.zeros((3, n_unk))
            a[:, col[("origin", chain)]:col[("origin", chain)] + 3] = seg_rot["palm"]
            for s in SEGMENTS[chain][:SEGMENTS[chain].index(seg)]:
                a[:, col[("bone", s)]:col[("bone", s)] + 3] = seg_rot[s]
            a[:, col[("marker", n)]:col[("marker", n)] + 3] = seg_rot[seg]
            ata += a.T @ a
            atb += a.T @ (x[k] - wrist)
    sol = np.linalg.solve(ata, atb)
    got = {p: sol[col[p]:col[p] + 3] for p in params}
    bones = dict(cal.bones_m)
    for c in CHAINS:
        for s in SEGMENTS[c][:2]:
            bones[s] = got[("bone", s)]
        tip_marker = [n for n in names if model.marker_segment[n] == SEGMENTS[c][2]]
        if tip_marker:  # the fingertip lies under its marker along the distal segment
            m = got[("marker", tip_marker[0])]
            bones[SEGMENTS[c][2]] = np.array([0.0, 0.0, min(m[2], -1e-3)])
    offsets = dict(cal.marker_offsets_m)
    offsets.update({n: got[(k, n)] for k, n in params if k == "marker"})
    return replace(
        cal,
        chain_origins_m={c: got[("origin", c)] for c in CHAINS},
        bones_m=bones,
        marker_offsets_m=offsets,
    )


def _pooled_frames(paths: list[str], frames_per_recording: int, markerset: MarkerSet,
                   seconds: float | None = None) -> tuple[np.ndarray, int]:
    """Labeled frames (F, M, 3) mm from every recording under paths: the first ``seconds`` of
    each (all of it when None), evenly sampled to at most frames_per_recording, left hands (by
    the recording's side) mirrored into right ones; and the number of recordings.
    """
    from ..recordings import find_recordings, load_recording

    pooled = []
    for path in find_recordings(paths):
        rec = load_recording(path)
        x = rec.in_markerset(markerset)
        if seconds is not None:
            x = x[: max(int(round(seconds * rec.rate_hz)), 1)]
        x = x[np.linspace(0, len(x) - 1, min(frames_per_recording, len(x))).astype(int)]
        pooled.append(mirror_points(x) if rec.side == "left" else x)
    if not pooled:
        raise CalibrationError(f"no recordings (.trc, .csv, .c3d) under {paths}")
    return np.concatenate(pooled), len(pooled)


def add_arguments(parser) -> None:
    """``handbridge calibrate``: the flags."""
    parser.add_argument("paths", nargs="+", metavar="PATH",
                        help="labeled recordings of one hand (.trc, Motive .csv, .c3d) or "
                             "folders of them; a file named *_left.* is a left hand")
    parser.add_argument("--out", required=True, metavar="FILE", help="calibration JSON to write")
    parser.add_argument("--seconds", type=float, metavar="S",
                        help="use only the first S seconds of each recording (a calibration "
                             "take at the start of a session); default: all of it")
    parser.add_argument("--frames-per-recording", type=int, default=120,
                        help="frames used from each recording, evenly spread (default 120)")
    parser.add_argument("--population", action="store_true",
                        help="start from the anthropometric estimate instead of the default "
                             "template (how bridge/data/han19_ik_calibration.json is made)")


def calibrate_recordings(paths: list[str], frames_per_recording: int = 120,
                         seconds: float | None = None,
                         population: bool = False) -> tuple[Calibration, str]:
    """The calibration of labeled recordings of one hand (files or folders; ``*_left.*``
    mirrored), as ``handbridge calibrate`` makes it, and a line saying what it came from.
    """
    ms = default_markerset()
    frames, n_rec = _pooled_frames(paths, frames_per_recording, ms, seconds)
    what = f"{n_rec} recording(s), {len(frames)} frames"
    if population:
        cal = Calibration.estimate(frames, ms, side="right", template=None, refine_frames=200,
                                   source=f"population default: {what} (han2018, CC BY-NC 4.0)")
    else:
        names = ", ".join(Path(p).name for p in paths)
        first = f", first {seconds:g} s" if seconds is not None else ""
        cal = Calibration.estimate(frames, ms, side="right", source=f"{names}{first}")
    return replace(cal, side=None), what  # the canonical right hand: it serves either side


def run(args) -> int:
    """Estimate a calibration from labeled recordings and save it (see ``add_arguments``)."""
    cal, what = calibrate_recordings(args.paths, args.frames_per_recording, args.seconds,
                                     args.population)
    cal.save(args.out)
    residual = cal.info.get("residual_after_mm", float("nan"))
    print(f"{args.out}: {what}, IK residual after calibration {residual:.2f} mm")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m bridge.ik.calibration``: the same as ``handbridge calibrate``."""
    import argparse

    parser = argparse.ArgumentParser(description="estimate a hand calibration")
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
