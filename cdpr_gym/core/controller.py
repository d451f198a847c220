"""The master control loop shared by the simulated and the real master, one cycle per call:
cable lengths → FK → fixture test → clutch/mapping → haptic + gravity wrench → tension distribution.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from cdpr_gym.core.calibration import l0_from_home
from cdpr_gym.core.fk import ForwardKinematics
from cdpr_gym.core.geometry import TENSION_MODES, CdprGeometry
from cdpr_gym.core.haptics import EllipsoidFixture, VirtualFixture
from cdpr_gym.core.kinematics import structure_matrix
from cdpr_gym.core.mapping import HandMapping
from cdpr_gym.core.statics import check_home_statics, gravity_wrench
from cdpr_gym.core.tension import distribute_tensions, tensions_to_currents

__all__ = ["HandOutput", "HandController", "DualOutput", "DualController", "TENSION_MODES", "FROM_GEOMETRY",
           "ORIENTATION_HOLD", "control_mode"]

#: HandController's orientation_hold default: the geometry's own (CdprGeometry.orientation_hold).
FROM_GEOMETRY = "geometry"
#: The orientation hold (k N·m/rad, d N·m·s/rad) of 'measured' mode on a layout whose YAML names none.
ORIENTATION_HOLD = (1.0, 0.03)


def control_mode(geometry: CdprGeometry, tension_mode: str | None = None,
                 orientation_hold: tuple[float, float] | None | str = FROM_GEOMETRY) -> tuple[str, tuple | None]:
    """The (tension mode, orientation hold (k N·m/rad, d N·m·s/rad) or None) the core drives `geometry` with.
    tension_mode None: the geometry's (CdprGeometry.tension_mode). orientation_hold: (k, d); None (passive);
    FROM_GEOMETRY: the geometry's own in a layout made for the measured mode, else ORIENTATION_HOLD; "on": the
    geometry's own, else ORIENTATION_HOLD. A hold acts in the measured mode only (None in the nominal one)."""
    mode = geometry.tension_mode if tension_mode is None else tension_mode
    if mode not in TENSION_MODES:
        raise ValueError(f"tension_mode: expected one of {TENSION_MODES}, got {mode!r}")
    if isinstance(orientation_hold, str):
        if orientation_hold == FROM_GEOMETRY:
            own = geometry.tension_mode == "measured"
            orientation_hold = geometry.orientation_hold if own else ORIENTATION_HOLD
        elif orientation_hold == "on":
            orientation_hold = geometry.orientation_hold or ORIENTATION_HOLD
        else:
            raise ValueError(f"orientation_hold: expected (k, d), None, 'on' or {FROM_GEOMETRY!r}, got "
                             f"{orientation_hold!r}")
    hold = None if orientation_hold is None or mode == "nominal" else tuple(map(float, orientation_hold))
    return mode, hold


@dataclasses.dataclass(slots=True)
class HandOutput:
    """One hand's cycle. pose (6,) FK pose (last good one when FK failed); X_m, X_s (8,); wrench (6,) the
    cables' target wrench; tensions (m,) N; currents (m,) A (clipped to the motor limit, computed on access)."""

    pose: np.ndarray
    fk_converged: bool
    fk_residual: float
    X_m: np.ndarray
    X_s: np.ndarray
    inside: bool
    engaged: bool
    halted: bool
    wrench: np.ndarray
    tensions: np.ndarray
    tension_feasible: bool
    geometry: CdprGeometry

    @property
    def currents(self) -> np.ndarray:
        """Spool motor currents (m,) A for the tensions."""
        return tensions_to_currents(self.tensions, self.geometry)


class HandController:
    """One hand: geometry, l0 (m,) (default: Δl = 0 at the home pose), fixture (default: the geometry's
    ellipsoid at home), mapping, FK. `external_force` (3,) N (e.g. follower contact) is added to the haptics.

    tension_mode (default: the geometry's, CdprGeometry.tension_mode): how the tensions are solved
    (cdpr_gym.core.stiffness explains the physics):
      'nominal' — the seed's mode and the default layout's: only the translational force, with the structure matrix
      of the nominal (zero) orientation at the FK position, so the tension pattern does not follow the platform's
      tilt and the cables' passive (geometric) stiffness holds it upright, however late the tensions arrive;
      'measured' — the full wrench (forces and moments) with the structure matrix of the FK pose: every moment is
      cancelled at the measured pose, so the platform's orientation is neutral and needs the orientation hold (the
      crossed layout, cdpr_<side>_crossed.yaml).
    orientation_hold: (k N·m/rad, d N·m·s/rad) adds τ = −k·θ − d·θ̇ (θ: FK XYZ Euler angles) to the cable wrench
    in 'measured' mode (it needs a fast loop: ~1 ms from reading to tension; 'nominal' mode ignores it); None: no
    hold; default
    FROM_GEOMETRY: in 'measured' mode the geometry's (CdprGeometry.orientation_hold, the crossed layout's) or, for
    a layout made for the nominal mode, ORIENTATION_HOLD.
    pretension: the preferred tension (N, scalar or (m,)) whose null-space part (internal force) the tensions
    keep; None = mid-range of [f_min, f_max]. The geometric stiffness grows with it.
    """

    def __init__(
        self,
        geometry: CdprGeometry,
        mapping: HandMapping,
        l0: np.ndarray | None = None,
        fixture: VirtualFixture | None = None,
        fk: ForwardKinematics | None = None,
        gravity_compensation: bool = True,
        orientation_hold: tuple[float, float] | None | str = FROM_GEOMETRY,
        tension_mode: str | None = None,
        pretension: float | np.ndarray | None = None,
    ) -> None:
        check_home_statics(geometry)
        tension_mode, hold = control_mode(geometry, tension_mode, orientation_hold)
        self.geometry = geometry
        self.mapping = mapping
        self.l0 = l0_from_home(geometry) if l0 is None else np.asarray(l0, dtype=float).copy()
        if self.l0.shape != (geometry.m,) or not np.all(np.isfinite(self.l0)):
            raise ValueError(f"controller.l0: expected {geometry.m} finite lengths, got {self.l0.shape}")
        if fixture is None:
            fixture = EllipsoidFixture(geometry.home_pose[:3], geometry.fixture_radii)
        self.fixture = fixture
        self.fk = fk if fk is not None else ForwardKinematics(geometry)
        self.gravity_compensation = gravity_compensation
        self.orientation_hold = hold
        self.external_force = np.zeros(3)
        self.halt_force = np.zeros(3)  # the follower's reach limit, rendered as the virtual wall (notify_follower)
        self.tension_mode = tension_mode
        self._lo = np.full(geometry.m, geometry.f_min, dtype=float)
        self._hi = np.full(geometry.m, geometry.f_max, dtype=float)
        mid = 0.5 * (geometry.f_min + geometry.f_max)
        self.pretension = np.broadcast_to(np.asarray(mid if pretension is None else pretension, dtype=float),
                                          (geometry.m,)).copy()
        if not np.all((self.pretension >= geometry.f_min) & (self.pretension <= geometry.f_max)):
            raise ValueError(f"pretension: must lie in [f_min, f_max] = [{geometry.f_min}, {geometry.f_max}] N, "
                             f"got {pretension}")
        self.reset()

    def reset(self) -> None:
        """Forget the warm start and disengage."""
        self.pose: np.ndarray | None = None  # last converged FK pose, at time self._t_pose
        self._t_pose = 0.0
        self._rate = np.zeros(6)  # pose rate between the last two converged poses, m/s, rad/s
        self.mapping.reset()
        self.external_force = np.zeros(3)
        self.halt_force = np.zeros(3)

    def _warm_start(self, t: float) -> np.ndarray | None:
        """The last pose moved on at its rate to time t (constant-velocity prediction); None before the first."""
        if self.pose is None:
            return None
        return self.pose + self._rate * (t - self._t_pose)

    def cycle(self, delta_l: np.ndarray, gimbal: np.ndarray, engage: bool, t: float) -> HandOutput:
        """One control cycle from Δl (m,) m, gimbal joints (5,) rad, clutch engaged?, time t (s)."""
        g = self.geometry
        res = self.fk.solve(self.l0 + np.asarray(delta_l, dtype=float), self._warm_start(t))
        if res.converged:
            if self.pose is not None and t > self._t_pose:
                self._rate = (res.pose - self.pose) / (t - self._t_pose)
            else:
                self._rate = np.zeros(6)
            self.pose, self._t_pose = res.pose, t
        else:
            self._rate = np.zeros(6)
        pose = self.pose if self.pose is not None else self.fk.coarse_start
        q_t = pose[:3]
        inside = self.fixture.contains(q_t)
        mo = self.mapping.update(q_t, gimbal, engage, inside and res.converged)
        # the cables' wrench: gravity compensation + haptics (+ orientation hold), in scalar math (hot path)
        fx, fy, fz = (self.fixture.force(q_t, t) + self.external_force + self.halt_force).tolist()
        gx, gy, gz, tx, ty, tz = gravity_wrench(g, pose).tolist() if self.gravity_compensation else (0.0,) * 6
        if self.orientation_hold is not None:
            k, d = self.orientation_hold
            (a, b, c), (ra, rb, rc) = pose[3:6].tolist(), self._rate[3:6].tolist()
            tx, ty, tz = tx - k * a - d * ra, ty - k * b - d * rb, tz - k * c - d * rc
        wrench = np.array((gx + fx, gy + fy, gz + fz, tx, ty, tz))
        if self.tension_mode == "nominal":
            W = structure_matrix(g, np.array((*q_t.tolist(), 0.0, 0.0, 0.0)))[:3]
            td = distribute_tensions(W, wrench[:3], self._lo, self._hi, preferred=self.pretension)
        else:
            td = distribute_tensions(structure_matrix(g, pose), wrench, self._lo, self._hi, preferred=self.pretension)
        return HandOutput(
            pose=pose.copy(),
            fk_converged=res.converged,
            fk_residual=res.residual,
            X_m=mo.X_m,
            X_s=mo.X_s,
            inside=inside,
            engaged=mo.engaged,
            halted=mo.halted,
            wrench=wrench,
            tensions=td.tensions,
            tension_feasible=td.feasible,
            geometry=g,
        )


@dataclasses.dataclass(slots=True)
class DualOutput:
    """Both hands' cycle: action (16,) = left X_s ‖ right X_s, and each hand's output."""

    action: np.ndarray
    left: HandOutput
    right: HandOutput


class DualController:
    """Left and right HandController driven by a MasterDevice's readings; clutch from the 'clutch' button
    (pressed = disengaged, released = engaged)."""

    def __init__(self, left: HandController, right: HandController) -> None:
        self.left, self.right = left, right

    def reset(self) -> None:
        self.left.reset()
        self.right.reset()

    def cycle(self, readings: tuple, t: float | None = None) -> DualOutput:
        """readings: (left, right) HandReading; t defaults to the left reading's timestamp (s)."""
        rl, rr = readings
        t = rl.timestamp if t is None else t
        lo = self.left.cycle(rl.delta_l, rl.gimbal, not rl.buttons.get("clutch", False), t)
        ro = self.right.cycle(rr.delta_l, rr.gimbal, not rr.buttons.get("clutch", False), t)
        return DualOutput(np.concatenate([lo.X_s, ro.X_s]), lo, ro)

    def set_follower_targets(self, action: np.ndarray) -> None:
        """Align both mappings with a follower action (16,) (e.g. the env's pose after reset)."""
        a = np.asarray(action, dtype=float)
        self.left.mapping.set_follower_target(a[:8])
        self.right.mapping.set_follower_target(a[8:])

    def notify_follower(self, contact_force: np.ndarray | None = None, reach_offset: np.ndarray | None = None) -> None:
        """Follower feedback: contact forces (2, 3) N (left, right) rendered on the handles (master frame); a
        follower arm's reach limit, reach_offset (2, 3) m (reached minus asked target, follower frame; zero in
        reach): the hand feels the virtual wall's force σ (the fixture's gain, 3 N by default) toward the reachable
        side, as at its own wall."""
        if contact_force is not None:
            f = np.asarray(contact_force, dtype=float).reshape(2, 3)
            self.left.external_force = self.left.mapping.frame.T @ f[0]
            self.right.external_force = self.right.mapping.frame.T @ f[1]
        if reach_offset is not None:
            off = np.asarray(reach_offset, dtype=float).reshape(2, 3)
            for hand, o in zip((self.left, self.right), off, strict=True):
                d = hand.mapping.frame.T @ o
                n = float(np.linalg.norm(d))
                gain = float(getattr(hand.fixture, "gain", 3.0))
                hand.halt_force = d * (gain / n) if n > 1e-6 else np.zeros(3)

