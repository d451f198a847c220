"""Markdown + PNG report of a record → train → eval run: success rate with its 95 % interval, the learning curve
(training loss and the success of intermediate checkpoints), a comparison table of settings and a strip of
frames from one successful and one failed evaluation episode."""

from __future__ import annotations

import json
import os
from pathlib import Path

from policies.evaluate import wilson_interval

COMPARISON_KEYS = ("setting", "successes", "episodes", "train_minutes", "load_avg")


def comparison_row(setting: str, successes: int, episodes: int, train_minutes: float, load_avg: float) -> dict:
    """One row of a comparison table: a setting's success k/n on unseen seeds, its training minutes and the
    machine's 1-min load average while it trained."""
    return dict(zip(COMPARISON_KEYS, (setting, int(successes), int(episodes), float(train_minutes),
                                      float(load_avg)), strict=True))


def comparison_markdown(rows: list[dict]) -> list[str]:
    """Markdown table lines: setting, success k/n (%), Wilson 95 % CI, train minutes, load average."""
    lines = ["| setting | success | Wilson 95% CI | train min | load avg |", "|---|---|---|---|---|"]
    for r in rows:
        k, n = r["successes"], r["episodes"]
        lo, hi = wilson_interval(k, n)
        lines.append(f"| {r['setting']} | {k}/{n} ({k / max(n, 1):.0%}) | {lo:.0%}..{hi:.0%} | "
                     f"{r['train_minutes']:.1f} | {r['load_avg']:.1f} |")
    return lines


def plot_report(
    png: str | Path,
    curve: list[tuple[int, float]],
    success_rate: float,
    ci95: tuple[float, float],
    title: str,
    success_curve: list[tuple[int, float]] = (),
    strips: dict | None = None,
) -> None:
    """Training loss (log scale) and intermediate-checkpoint success vs optimizer step, the final success rate
    with its Wilson 95 % CI, and below them the frame strips (success, failure) when given."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    strips = {k: v for k, v in (strips or {}).items() if v}
    n_strip = max((len(v) for v in strips.values()), default=0)
    rows = 1 + len(strips)
    fig = plt.figure(figsize=(12, 4 + 1.8 * len(strips)))
    grid = fig.add_gridspec(rows, max(n_strip, 4), height_ratios=[2.2] + [1] * len(strips))
    ax_loss = fig.add_subplot(grid[0, : max(n_strip, 4) - 1])
    ax_sr = fig.add_subplot(grid[0, -1])
    if curve:
        steps, losses = zip(*curve, strict=True)
        ax_loss.plot(steps, losses, marker=".", color="tab:blue", label="training loss")
        ax_loss.set_yscale("log")
    ax_loss.set_xlabel("optimizer step")
    ax_loss.set_ylabel("training loss (window mean)")
    ax_loss.set_title("learning curve")
    ax_loss.grid(True, alpha=0.3)
    if success_curve:
        ax_s = ax_loss.twinx()
        s_steps, rates = zip(*success_curve, strict=True)
        ax_s.plot(s_steps, rates, marker="o", color="tab:green", label="checkpoint success")
        ax_s.set_ylim(0, 1)
        ax_s.set_ylabel("success rate (unseen seeds)", color="tab:green")
    lo, hi = ci95
    ax_sr.bar([0], [success_rate], yerr=[[success_rate - lo], [hi - success_rate]], capsize=8, color="tab:green")
    ax_sr.set_xticks([])
    ax_sr.set_ylim(0, 1)
    ax_sr.set_ylabel("success rate")
    ax_sr.set_title(f"{success_rate:.0%}\n(95% CI {lo:.0%}..{hi:.0%})")
    for r, (kind, frames) in enumerate(sorted(strips.items(), reverse=True), start=1):
        for c, frame in enumerate(frames):
            ax = fig.add_subplot(grid[r, c])
            ax.imshow(frame)
            ax.set_xticks([])
            ax.set_yticks([])
            if c == 0:
                ax.set_ylabel(kind, fontsize=12)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(png, dpi=90)
    plt.close(fig)


def write_report(
    out: str | Path,
    summary: dict,
    curve: list[tuple[int, float]],
    eval_result,
    comparisons: list[dict] = (),
) -> Path:
    """Write OUT/report.md and OUT/report.png for a pipeline summary, an EvalResult and comparison rows
    (`comparison_row`); returns the md path."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    lo, hi = eval_result.ci95
    title = f"{summary['task']}: {summary['policy']} ({summary['preset']}) on {summary['demos']} demos"
    success_curve = [tuple(p) for p in summary.get("success_curve", [])]
    plot_report(out / "report.png", curve, eval_result.success_rate, (lo, hi), title, success_curve,
                eval_result.strips)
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
        ("failures by the phase they ended in",
         ", ".join(f"{phase} {n}" for phase, n in eval_result.failures.items()) or "none"),
    ]
    if "load_avg" in summary:
        rows.append(("machine load (1-min average)", f"{summary['load_avg']:.1f}"))
    lines = [f"# {title}", "", "| | |", "|---|---|", *(f"| {k} | {v} |" for k, v in rows), ""]
    lines += ["![learning curve, success rate and frames of a success and a failure](report.png)", ""]
    if success_curve:
        lines += ["Success of intermediate checkpoints (first evaluation seeds): "
                  + ", ".join(f"step {s}: {r:.0%}" for s, r in success_curve), ""]
    if comparisons:
        lines += ["## Comparisons (same unseen evaluation seeds)", "", *comparison_markdown(list(comparisons)), ""]
    if eval_result.videos:
        lines += ["Videos:", "", *(f"- [{Path(v).name}]({os.path.relpath(v, out)})" for v in eval_result.videos), ""]
    lines += ["Summary JSON:", "", "```json", json.dumps(summary, indent=2), "```", ""]
    md = out / "report.md"
    md.write_text("\n".join(lines))
    return md
