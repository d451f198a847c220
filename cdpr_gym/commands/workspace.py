"""`cdpr workspace`: wrench-feasible workspace of the default (or a given) geometry, PNG plots and a summary, and
the passive orientation of the core's 'nominal' tension mode: a rotational-stiffness / passive-rotation map (PNG),
the fraction of the fixture under 15° of passive rotation and the force margin at that orientation. Whether the
fixture is renderable is judged as the geometry's tension mode drives it: a 'nominal' layout (the default) at its
passive equilibrium orientation (force rows), a 'measured' one (crossed) at zero orientation (all six rows)."""

from __future__ import annotations

from pathlib import Path

from cdpr_gym.commands import write_json
from cdpr_gym.errors import ValidationError


def add_arguments(parser) -> None:
    parser.add_argument("--side", choices=["left", "right", "both"], default="both")
    parser.add_argument("--geometry", type=Path, default=None, help="geometry YAML instead of the shipped default")
    parser.add_argument("--spacing", type=float, default=0.03, help="grid spacing, m")
    parser.add_argument("--haptic-force", type=float, default=5.0, help="largest fixture force to render, N")
    parser.add_argument("--orientation-deg", type=float, default=15.0, help="orientation workspace range, deg")
    parser.add_argument("--pretension", type=float, default=None,
                        help="preferred cable tension of the 'nominal' tension mode, N (default mid-range)")
    parser.add_argument("--out", type=Path, default=Path("out/workspace"), help="folder for the PNG plots")
    parser.add_argument("--json", type=Path, default=None, help="write the summary here")


def run(args) -> int:
    import numpy as np

    from cdpr_gym.core import CdprGeometry
    from cdpr_gym.core.stiffness import analyse_passive
    from cdpr_gym.core.workspace import analyse_workspace
    from cdpr_gym.studies.plots import plot_stiffness, plot_workspace, progress_bar

    if args.pretension is not None and not np.isfinite(args.pretension):
        raise ValidationError(f"--pretension must be finite, got {args.pretension}")
    if args.spacing <= 0 or args.haptic_force < 0:
        raise ValidationError(f"--spacing must be > 0 and --haptic-force ≥ 0, got {args.spacing} m and "
                              f"{args.haptic_force} N")
    if args.geometry:
        geometries = [CdprGeometry.from_yaml(args.geometry)]
    else:
        sides = ["left", "right"] if args.side == "both" else [args.side]
        geometries = [CdprGeometry.default(s) for s in sides]
    args.out.mkdir(parents=True, exist_ok=True)
    summary = {}
    for g in geometries:
        res = analyse_workspace(g, spacing=args.spacing, haptic_force=args.haptic_force,
                                orientation_range=np.deg2rad(args.orientation_deg),
                                progress=progress_bar(f"{g.name} orientations"))
        png = args.out / f"{g.name}_workspace.png"
        plot_workspace(res, g, str(png))
        s = res.summary()
        passive = analyse_passive(g, res.points, args.haptic_force, args.pretension)
        stiff_png = args.out / f"{g.name}_stiffness.png"
        plot_stiffness(passive, g, args.spacing, str(stiff_png))
        s.update(fixture_litres=round(float(4 / 3 * np.pi * np.prod(g.fixture_radii) * 1000), 2),
                 haptic_force_N=args.haptic_force, plot=str(png), nominal_mode=passive.summary(),
                 stiffness_plot=str(stiff_png))
        p = s["nominal_mode"]
        if g.tension_mode == "nominal":
            ok, judged = p["fixture_renderable_at_passive_orientation"], "at the passive orientation, force rows"
        else:
            ok, judged = s["fixture_inside"], "at zero orientation, all rows"
        s.update(tension_mode=g.tension_mode, fixture_renderable=ok, fixture_judged=judged)
        summary[g.name] = s
        print(f"{g.name}: zero-orientation WFW {s['zero_orientation_litres']} L, orientation WFW "
              f"{s['orientation_litres']} L, fixture {s['fixture_litres']} L inside: {s['fixture_inside']} "
              f"(scale margin {s['fixture_scale_margin']:+.0%}), plot {png}")
        print(f"{g.name} nominal tension mode: passive rotation < 15° on {p['passive_below_15_fraction_fixture']:.1%} "
              f"of the fixture, min rotational stiffness {p['min_rotational_stiffness_fixture']} N·m/rad, force "
              f"margin at the passive orientation {p['force_margin_fixture_min_N']} N, plot {stiff_png}")
        print(f"{g.name} ({g.tension_mode} tension mode): fixture renderable at ±{args.haptic_force} N "
              f"{s['fixture_judged']}: {s['fixture_renderable']}")
    write_json(args.json, summary)
    return 0
