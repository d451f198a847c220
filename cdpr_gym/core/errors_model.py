"""Error sources of a real CDPR master that the nominal model ignores, as pure math (the sim master applies them).

`ErrorModel` is one options set; `ErrorModel.paper()` holds the seed device's tolerances, each from a published
or datasheet figure (cited per field), `ErrorModel.none()` the ideal device. Its `draw(geometry, rng)` gives one
device's true parameters (`DeviceErrors`). The functions map the true cable path to what the spool encoder reads:

- `pulley_path_lengths`: cable path length from a swivelling outlet pulley of radius r (wrap + free length; the
  exit point moves with the cable angle; WireX `doInverseKinematicsPulleyEx`, CASPR `BaseRotatingPulleyAttachment`).
- `unstretched_lengths`: the cable's unstretched length under tension f for axial stiffness EA (linear spring).
- `spool_angles`: spool rotation that pays out a length, with the wound radius changing by one cable diameter per
  layer (continuous spiral).
- `compensate_delta_l`: the core's side: Δl corrected for the winding and the stretch under the commanded tensions
  from the datasheet values (as Hangprinter's flex compensation), before calibration and FK.

Units SI (m, N, rad). Pure numpy.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from cdpr_gym.core.geometry import CdprGeometry
from cdpr_gym.core.kinematics import cable_lengths

__all__ = ["ErrorModel", "DeviceErrors", "pulley_path_lengths", "unstretched_lengths", "spool_angles",
           "compensate_delta_l"]


@dataclasses.dataclass(frozen=True)
class ErrorModel:
    """Tolerances of one master hand; 0 (or inf for `cable_ea`) switches a source off.

    anchor_error m: each anchor coordinate is off by U(−e, e) (the calibrated outlet position).
    spool_radius_tolerance m: each spool's effective winding radius is off by U(−t, t).
    cable_diameter m: the wound radius shrinks by this per layer paid out; spool_width m sets the turns per layer.
    cable_ea N: the cable's axial stiffness E·A (series elasticity: the encoder sees the unstretched length).
    pulley_radius m: outlet pulley radius (0: a point outlet, as the nominal model).
    quantise: the encoder rounds to whole counts (geometry.encoder_counts per revolution).
    tracker_noise m: RMS 3-D error of the motion-capture "measured" position (N(0, σ/√3) per axis).
    """

    anchor_error: float = 0.0
    spool_radius_tolerance: float = 0.0
    cable_diameter: float = 0.0
    spool_width: float = 0.01
    cable_ea: float = math.inf
    pulley_radius: float = 0.0
    quantise: bool = True
    tracker_noise: float = 0.0

    def __post_init__(self) -> None:
        for name in ("anchor_error", "spool_radius_tolerance", "cable_diameter", "pulley_radius", "tracker_noise"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"ErrorModel.{name}: must be a finite number >= 0, got {value}")
        if not self.spool_width > 0 or not self.cable_ea > 0:
            raise ValueError(f"ErrorModel: spool_width and cable_ea must be > 0, got {self.spool_width}, "
                             f"{self.cable_ea}")

    @classmethod
    def none(cls) -> ErrorModel:
        """The ideal device: only the encoder's whole counts (what the sim always had)."""
        return cls()

    @classmethod
    def paper(cls) -> ErrorModel:
        """The seed device (Cheng & Hughes: XL330 spools, 3D-printed spools and pulleys, Dingbear braid, OptiTrack).

        anchor_error 2 mm: the seed's OptiTrack anchor calibration, "approximately ±2 mm".
        spool_radius_tolerance 0.2 mm: FDM print tolerance ±0.15 %, lower limit ±0.2 mm (Hubs/Protolabs
        "industrial FDM" published tolerance), on the 8.5 mm spool.
        cable_diameter 0.4 mm, spool_width 10 mm: a 50 lb UHMWPE braid (Dingbear 1093 yd line class, 0.40 mm
        nominal) on a 10 mm-wide spool (the seed gives no width; assumed): 25 turns per layer.
        cable_ea 2600 N: Hangprinter's measured 20,000 N spring constant per unit length for its 1.1 mm Dyneema
        braid (RepRapFirmware HangprinterKinematics, "Garda 1.1"), scaled by cross-section to 0.40 mm.
        pulley_radius 5 mm: a 3D-printed outlet pulley (the seed names 3D-printed pulleys; radius assumed).
        tracker_noise 1.2 mm: the seed's OptiTrack error figure.
        """
        return cls(anchor_error=2e-3, spool_radius_tolerance=0.2e-3, cable_diameter=0.4e-3, spool_width=10e-3,
                   cable_ea=2600.0, pulley_radius=5e-3, quantise=True, tracker_noise=1.2e-3)

    @property
    def layer_pitch(self) -> float:
        """Radius change per spool radian paid out, m/rad: cable diameter per layer of width/diameter turns."""
        d = self.cable_diameter
        return d * d / (2 * math.pi * self.spool_width) if d else 0.0

    @property
    def active(self) -> bool:
        """Any source besides anchor error, quantisation and tracker noise (the encoder path needs the model)."""
        return bool(self.spool_radius_tolerance or self.cable_diameter or math.isfinite(self.cable_ea)
                    or self.pulley_radius)

    def draw(self, geometry: CdprGeometry, rng: np.random.Generator) -> DeviceErrors:
        """One device's true parameters for `geometry` (the nominal one)."""
        m = geometry.m
        anchors = geometry.anchors + rng.uniform(-self.anchor_error, self.anchor_error, (m, 3))
        radii = geometry.spool_radius + rng.uniform(-self.spool_radius_tolerance, self.spool_radius_tolerance, m)
        # the spool feeds the cable horizontally toward the frame's centre (spools outboard on the rails)
        out = anchors[:, :2] - geometry.home_pose[:2]
        feed = np.zeros((m, 3))
        feed[:, :2] = -out / np.linalg.norm(out, axis=1, keepdims=True)
        return DeviceErrors(self, anchors, radii, feed)


@dataclasses.dataclass(frozen=True)
class DeviceErrors:
    """One drawn device: anchors (m, 3) m, the true outlets (the pulley's exit point at the home pose);
    spool_radii (m,) m, the true winding radius at calibration; feed (m, 3) unit directions the cable runs in from
    the spool to its pulley."""

    model: ErrorModel
    anchors: np.ndarray
    spool_radii: np.ndarray
    feed: np.ndarray

    @property
    def layer_pitch(self) -> float:
        """Radius change per spool radian paid out, m/rad: cable diameter per layer of width/diameter turns."""
        return self.model.layer_pitch


def _pulley_centres(anchors, feed, radius, home_points):
    """Swivel-axis entry points P (m, 3) of pulleys of `radius` whose exit point at home_points (m, 3) is anchors."""
    u = home_points - anchors
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    ue = (u * feed).sum(-1, keepdims=True)
    n = u - ue * feed
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    un = (u * n).sum(-1, keepdims=True)
    centre = anchors - radius * (un * feed - ue * n)
    return centre - radius * n


def pulley_path_lengths(anchors: np.ndarray, feed: np.ndarray, radius: float, home_points: np.ndarray,
                        points: np.ndarray) -> np.ndarray:
    """Cable path lengths (..., m) m from each pulley's entry point to the platform attachments `points`
    (..., m, 3) m: wrap r·β plus free length √(d² − r²), the pulley swivelling about its feed line.
    anchors (m, 3): the exit points when the attachments are at home_points (m, 3); feed (m, 3) unit: the
    cable's direction into the pulley. radius 0 gives |points − anchors| (the nominal point outlet)."""
    points = np.asarray(points, dtype=float)
    if radius == 0:
        return np.linalg.norm(points - anchors, axis=-1)
    entry = _pulley_centres(anchors, feed, radius, home_points)
    v = points - entry
    ve = (v * feed).sum(-1)
    n = v - ve[..., None] * feed
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    c = entry + radius * n  # pulley centre, in the swivel plane through the feed line and the attachment
    w = points - c
    be, bn = (w * feed).sum(-1), (w * n).sum(-1)
    d2 = be * be + bn * bn
    free = np.sqrt(np.maximum(d2 - radius * radius, 0.0))
    alpha = np.arctan2(bn, be) - np.arctan2(free, radius)  # tangent point angle in the (feed, n) plane
    wrap = np.mod(alpha + 0.5 * np.pi, 2 * np.pi)
    return radius * wrap + free


def unstretched_lengths(lengths: np.ndarray, tensions: np.ndarray, ea: float) -> np.ndarray:
    """Unstretched length (m) of cables of stretched length `lengths` (m) under `tensions` (N), E·A = ea (N)."""
    return np.asarray(lengths, dtype=float) * (ea / (ea + np.asarray(tensions, dtype=float)))


def spool_angles(payout: np.ndarray, radii: np.ndarray, layer_pitch: float) -> np.ndarray:
    """Spool rotation (rad) that pays out `payout` (m, > 0: cable out) from a wound radius `radii` (m) at zero,
    the radius shrinking by `layer_pitch` m per radian paid out: payout = r·φ − ½·pitch·φ²."""
    payout = np.asarray(payout, dtype=float)
    if layer_pitch == 0:
        return payout / radii
    return 2 * payout / (radii + np.sqrt(radii * radii - 2 * layer_pitch * payout))


def compensate_delta_l(delta_l: np.ndarray, geometry: CdprGeometry, model: ErrorModel, tensions: np.ndarray,
                       calibration_tension: float | None = None) -> np.ndarray:
    """Encoder Δl (..., m) m corrected with the nominal spool radius, `model`'s winding (layer pitch) and cable E·A
    for the commanded `tensions` (..., m) N (calibration_tension N at the zero, default f_min): the change of the
    stretched (geometric) cable length, taking the nominal home lengths as the calibration lengths."""
    dl = np.asarray(delta_l, dtype=float)
    phi = dl / geometry.spool_radius
    payout = geometry.spool_radius * phi - 0.5 * model.layer_pitch * phi * phi
    if not math.isfinite(model.cable_ea):
        return payout
    f0 = geometry.f_min if calibration_tension is None else calibration_tension
    home = cable_lengths(geometry, geometry.home_pose)
    ea = model.cable_ea
    return (home * ea / (ea + f0) + payout) * (ea + np.asarray(tensions, dtype=float)) / ea - home
