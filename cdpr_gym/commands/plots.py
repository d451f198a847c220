"""What commands show besides text: matplotlib plots and tqdm progress bars for the pure library layers (the core
reports progress through a callback and returns arrays; the commands draw them). Imported only by commands."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from cdpr_gym.core.geometry import CdprGeometry
from cdpr_gym.core.stiffness import PassiveResult
from cdpr_gym.core.workspace import WorkspaceResult

__all__ = ["plot_workspace", "plot_stiffness", "progress_bar"]


def progress_bar(desc: str) -> Callable[[int, int], None]:
    """A `progress(done, total)` callback drawing a transient tqdm bar (it goes away once done == total)."""
    from tqdm import tqdm

    bar = None

    def progress(done: int, total: int) -> None:
        nonlocal bar
        if bar is None:
            bar = tqdm(total=total, desc=desc, leave=False)
        bar.update(done - bar.n)
        if done >= total:
            bar.close()

    return progress


def plot_workspace(result: WorkspaceResult, geometry: CdprGeometry, path: str) -> None:
    """PNG: mid-plane slices (xz, yz, xy) of both workspaces, the fixture ellipsoid and the anchors."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    c = geometry.home_pose[:3]
    r = geometry.fixture_radii
    fig, axs = plt.subplots(1, 3, figsize=(15, 5.2))
    t = np.linspace(0, 2 * np.pi, 200)
    for ax, (i, j, k) in zip(axs, [(0, 2, 1), (1, 2, 0), (0, 1, 2)]):
        sl = np.abs(result.points[:, k] - c[k]) <= result.spacing / 2 + 1e-9
        if not sl.any():
            near = np.argmin(np.abs(result.points[:, k] - c[k]))
            sl = np.isclose(result.points[:, k], result.points[near, k])
        p = result.points[sl]
        ax.scatter(p[result.orientation[sl], i], p[result.orientation[sl], j], s=6, c="#b9d7ea",
                   label="orientation WFW")
        ax.scatter(p[result.zero_orientation[sl], i], p[result.zero_orientation[sl], j], s=6, c="#2e86c1",
                   label="zero-orientation WFW")
        ax.plot(c[i] + r[i] * np.cos(t), c[j] + r[j] * np.sin(t), "r-", lw=2, label="virtual fixture")
        ax.scatter(geometry.anchors[:, i], geometry.anchors[:, j], marker="s", c="k", label="anchors")
        names = "xyz"
        ax.set_xlabel(f"{names[i]} (m)")
        ax.set_ylabel(f"{names[j]} (m)")
        ax.set_aspect("equal")
        ax.set_title(f"{names[i]}{names[j]} slice at {names[k]} = {c[k]:.3f} m")
    axs[0].legend(loc="lower left", fontsize=8)
    fig.suptitle(
        f"{geometry.name}: zero-orientation WFW {result.zero_orientation_litres:.1f} L, "
        f"orientation WFW {result.orientation_litres:.1f} L"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_stiffness(result: PassiveResult, geometry: CdprGeometry, spacing: float, path: str) -> None:
    """PNG: mid-plane slices (xz, yz, xy) of the smallest rotational stiffness eigenvalue (N·m/rad, top; < 0:
    the platform tips without an active hold) and of the passive rotation (deg, bottom; blank: tipped over) in the
    'nominal' tension mode, with the fixture ellipsoid."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    c, r = geometry.home_pose[:3], geometry.fixture_radii
    t = np.linspace(0, 2 * np.pi, 200)
    fig, axs = plt.subplots(2, 3, figsize=(15, 9.5))
    k = result.min_stiffness
    kmax = max(float(np.abs(k).max()), 1e-6)
    names = "xyz"
    for col, (i, j, n) in enumerate([(0, 2, 1), (1, 2, 0), (0, 1, 2)]):
        sl = np.abs(result.points[:, n] - c[n]) <= spacing / 2 + 1e-9
        if not sl.any():
            sl = np.isclose(result.points[:, n], result.points[np.argmin(np.abs(result.points[:, n] - c[n])), n])
        p = result.points[sl]
        for row, (values, cmap, label, vmin, vmax) in enumerate([
            (k[sl], "RdBu", "min rotational stiffness (N·m/rad)", -kmax, kmax),
            (result.rotation_deg[sl], "viridis", "passive rotation (deg)", 0.0, 30.0),
        ]):
            ax = axs[row, col]
            sc = ax.scatter(p[:, i], p[:, j], c=values, s=14, cmap=cmap, vmin=vmin, vmax=vmax, marker="s")
            ax.plot(c[i] + r[i] * np.cos(t), c[j] + r[j] * np.sin(t), "k-", lw=1.5)
            ax.set_xlabel(f"{names[i]} (m)")
            ax.set_ylabel(f"{names[j]} (m)")
            ax.set_aspect("equal")
            ax.set_title(f"{names[i]}{names[j]} slice at {names[n]} = {c[n]:.3f} m")
            fig.colorbar(sc, ax=ax, shrink=0.8, label=label)
    s = result.summary()
    fig.suptitle(f"{geometry.name}, tension mode 'nominal': passive rotation < 15° on "
                 f"{s['passive_below_15_fraction_fixture']:.1%} of the fixture, min stiffness there "
                 f"{s['min_rotational_stiffness_fixture']:.2f} N·m/rad")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
