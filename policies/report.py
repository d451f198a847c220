"""Markdown + PNG report of a train → eval run: success rate with its 95 % interval and the learning curve."""

from __future__ import annotations

import json
import os
from pathlib import Path


def plot_report(
    png: str | Path, curve: list[tuple[int, float]], success_rate: float, ci95: tuple[float, float], title: str
) -> None:
    """Two panels: training loss (log scale) vs optimizer step, and the eval success rate with its Wilson 95 % CI."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_loss, ax_sr) = plt.subplots(1, 2, figsize=(10, 4), gridspec_kw={"width_ratios": [3, 1]})
    if curve:
        steps, losses = zip(*curve, strict=True)
        ax_loss.plot(steps, losses, marker=".")
        ax_loss.set_yscale("log")
    ax_loss.set_xlabel("optimizer step")
    ax_loss.set_ylabel("training loss (window mean)")
    ax_loss.set_title("learning curve")
    ax_loss.grid(True, alpha=0.3)
    lo, hi = ci95
    ax_sr.bar([0], [success_rate], yerr=[[success_rate - lo], [hi - success_rate]], capsize=8, color="tab:green")
    ax_sr.set_xticks([])
    ax_sr.set_ylim(0, 1)
    ax_sr.set_ylabel("success rate")
    ax_sr.set_title(f"{success_rate:.0%} (95% CI {lo:.0%}..{hi:.0%})")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    plt.close(fig)


def write_report(out: str | Path, summary: dict, curve: list[tuple[int, float]], eval_result) -> Path:
    """Write OUT/report.md and OUT/report.png for a pipeline summary and an EvalResult; returns the md path."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    lo, hi = eval_result.ci95
    title = f"{summary['task']}: {summary['policy']} ({summary['preset']}) on {summary['demos']} demos"
    plot_report(out / "report.png", curve, eval_result.success_rate, (lo, hi), title)
    rows = [
        ("task", summary["task"]),
        (
            "demonstrations",
            f"{summary['demos']} ({summary['demo_source']}, demo success {summary['demo_success']:.0%})",
        ),
        ("policy / preset", f"{summary['policy']} / {summary['preset']}"),
        ("training", f"{summary['train_steps']} steps in {summary['train_minutes']:.1f} min"),
        ("final training loss", f"{curve[-1][1]:.4g}" if curve else "n/a"),
        ("evaluation", f"{eval_result.episodes} episodes, seeds {eval_result.seeds[0]}..{eval_result.seeds[-1]}"),
        ("success rate", f"**{eval_result.success_rate:.1%}** (Wilson 95% CI {lo:.1%}..{hi:.1%})"),
        ("mean episode length", f"{sum(eval_result.lengths) / max(1, eval_result.episodes):.0f} steps"),
    ]
    lines = [f"# {title}", "", "| | |", "|---|---|", *(f"| {k} | {v} |" for k, v in rows), ""]
    lines += ["![learning curve and success rate](report.png)", ""]
    if eval_result.videos:
        lines += ["Videos:", "", *(f"- [{Path(v).name}]({os.path.relpath(v, out)})" for v in eval_result.videos), ""]
    lines += ["Summary JSON:", "", "```json", json.dumps(summary, indent=2), "```", ""]
    md = out / "report.md"
    md.write_text("\n".join(lines))
    return md
