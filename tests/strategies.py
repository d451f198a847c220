"""Random CDPR geometries and workspace poses for property tests."""

import numpy as np

from cdpr_gym.core import CdprGeometry
from cdpr_gym.errors import ConfigError


def random_geometry(rng: np.random.Generator) -> CdprGeometry:
    """The default left geometry with anchors and attachments perturbed (up to 5 cm / 1 cm) and a random
    frame scale; still a valid, full-rank 8-cable robot (draws that fail validation, e.g. a radial layout that
    can no longer hold the gravity moment at home, are drawn again)."""
    base = CdprGeometry.default("left")
    centre = base.home_pose[:3]
    while True:
        scale = rng.uniform(0.8, 1.3)
        anchors = centre + (base.anchors - centre) * scale + rng.uniform(-0.05, 0.05, (8, 3))
        attachments = base.attachments * rng.uniform(0.7, 1.4) + rng.uniform(-0.01, 0.01, (8, 3))
        lower = base.pose_lower.copy()
        upper = base.pose_upper.copy()
        lower[:3] = centre + (lower[:3] - centre) * scale
        upper[:3] = centre + (upper[:3] - centre) * scale
        try:
            return base.replace(anchors=anchors, attachments=attachments, pose_lower=lower, pose_upper=upper)
        except ConfigError:
            continue


def random_poses(g: CdprGeometry, rng: np.random.Generator, n: int, max_angle_deg: float = 10.0) -> np.ndarray:
    """n poses (n, 6) inside the fixture ellipsoid with |q_o| ≤ max_angle_deg."""
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    p = g.home_pose[:3] + d * g.fixture_radii * rng.uniform(0, 1, (n, 1)) ** (1 / 3)
    o = rng.normal(size=(n, 3))
    o /= np.linalg.norm(o, axis=1, keepdims=True)
    o *= np.deg2rad(max_angle_deg) * rng.uniform(0, 1, (n, 1)) ** (1 / 3)
    return np.hstack([p, o])
