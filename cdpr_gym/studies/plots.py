"""What commands show besides text: matplotlib plots and tqdm progress bars for the pure library layers (the core
reports progress through a callback and returns arrays; the commands draw them). Imported only by commands."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from cdpr_gym.core.geometry import CdprGeometry
from cdpr_gym.core.stiffness import PassiveResult
from cdpr_gym.core.workspace import WorkspaceResult

__all__ = ["plot_workspace", "plot_stiffness", "progress_bar", "plot_displacement_cdf", "plot_orientation_estimates",
           "plot_haptic_trace"]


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


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_displacement_cdf(curves: dict[str, np.ndarray], path: str, title: str) -> None:
    """PNG: CDFs of displacement errors (mm) per named curve (m arrays), with the seed's 2 and 4 mm marks."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for name, err in curves.items():
        e = np.sort(np.asarray(err) * 1e3)
        ax.plot(e, np.arange(1, e.size + 1) / max(e.size, 1), label=f"{name} (n = {e.size})")
    for x in (2.0, 4.0):
        ax.axvline(x, color="grey", ls=":", lw=1)
    ax.axhline(0.8, color="grey", ls="--", lw=1, label="seed: 80 % < 4 mm")
    ax.set_xlabel("displacement error relative to the start pose (mm)")
    ax.set_ylabel("fraction of poses")
    ax.set_xlim(0, max(8.0, min(20.0, max(float(np.percentile(np.asarray(e) * 1e3, 99)) for e in curves.values()))))
    ax.set_ylim(0, 1.01)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_orientation_estimates(error_deg: np.ndarray, path: str, title: str) -> None:
    """PNG: the FK platform orientation error (deg) per axis from the coarse guess over the samples (Fig. 7)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.2))
    for k, name in enumerate(("roll (x)", "pitch (y)", "yaw (z)")):
        ax.plot(error_deg[:, k], ".", ms=2.5, label=name)
    ax.axhline(10, color="grey", ls="--", lw=1)
    ax.axhline(-10, color="grey", ls="--", lw=1, label="±10° (the seed's threshold)")
    ax.set_xlabel("sample")
    ax.set_ylabel("estimated − true orientation (deg)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, markerscale=4)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_haptic_trace(t: np.ndarray, felt: np.ndarray, commanded: np.ndarray, inside: np.ndarray, path: str) -> None:
    """PNG: the core's commanded haptic force and the force on the operator's hand (N, norms) vs time (s), outside
    the wall shaded."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(t, np.linalg.norm(commanded, axis=1), lw=0.8, color="#2e86c1", label="|commanded haptic force|")
    ax.plot(t, np.linalg.norm(felt, axis=1), "k", lw=1.2, label="|force on the hand|")
    out = ~np.asarray(inside, dtype=bool)
    ax.fill_between(t, 0, 1, where=out, color="red", alpha=0.12, transform=ax.get_xaxis_transform(),
                    label="outside the virtual wall")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("force on the operator's hand (N)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=3)
    ax.set_title("Haptic feedback at the virtual wall (vibrating repulsive force)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
