"""End to end: record scripted demos through the recorder → train a lerobot policy → evaluate → report.

    summary = run_pipeline("pick_place", demos=50, preset="cpu", out="runs/pp50")

OUT/data is the dataset (scripted operator on the simulated master by default, state only for the cpu preset,
the image presets' cameras at their image size), OUT/train the training run, OUT/eval.json the evaluation,
OUT/videos a few episodes, OUT/report.md + report.png the report. Evaluation seeds start at `eval_seed` (default
1000), away from the demos' seeds 0..N-1 (an overlap is refused), so the policy is scored on layouts it never
saw; the learning curve's success points are each intermediate checkpoint on the first `curve_episodes` of them.
Re-running with the same OUT reuses a complete dataset and resumes the training run.
"""

from __future__ import annotations

import json
import time
from pathlib import Path


def record_demos(task: str, demos: int, root: Path, master: str = "sim", cameras: tuple[str, ...] = (),
                 image_size: tuple[int, int] = (240, 320), fps: int = 50, follower: str = "seed") -> dict:
    """Record `demos` scripted episodes with the recorder (seeds 0..N-1; `cameras` at `image_size` (H, W),
    `fps` frames per second, on `follower`'s arms), or reuse a complete dataset at `root`; returns {"episodes",
    "success_rate", "minutes", "master"}."""
    from policies.experts import make_expert
    from recorder.dataset import read_episode_metadata
    from recorder.session import RecordConfig, record

    meta = read_episode_metadata(root)
    t0 = time.perf_counter()
    if not meta:
        record(RecordConfig(task=task, root=root, episodes=demos, master=master, operator="scripted", cameras=cameras,
                            image_size=tuple(image_size), fps=int(fps), expert_factory=make_expert,
                            follower=follower))
        meta = read_episode_metadata(root)
    elif len(meta) != demos:
        raise ValueError(f"out: {root} holds {len(meta)} episodes, not {demos}; choose another --out")
    return {
        "episodes": len(meta),
        "success_rate": sum(bool(m["success"]) for m in meta) / len(meta),
        "minutes": (time.perf_counter() - t0) / 60.0,
        "master": master,
    }


def checkpoint_success(run_dir: Path, task: str, seeds: list[int], envs: int) -> list[tuple[int, float]]:
    """(step, success rate on `seeds`) of each saved checkpoint of a training run but the last."""
    from policies.agents import PolicyAgent
    from policies.evaluate import evaluate

    steps = sorted(int(d.name) for d in (run_dir / "checkpoints").iterdir() if d.name.isdigit())
    points = []
    for step in steps[:-1]:
        agent = PolicyAgent(run_dir / "checkpoints" / f"{step:06d}" / "pretrained_model")
        points.append((step, evaluate(agent, task, seeds=seeds, progress=False, envs=envs).success_rate))
    return points


def run_pipeline(
    task: str = "pick_place",
    demos: int = 50,
    preset: str = "cpu",
    out: str | Path = "runs/pipeline",
    policy: str = "act",
    steps: int | None = None,
    eval_episodes: int = 50,
    eval_seed: int = 1000,
    videos: int = 2,
    master: str = "sim",
    threads: int | None = None,
    workers: int | None = None,
    envs: int | None = None,
    curve_episodes: int = 10,
    comparisons=(),
    follower: str = "seed",
) -> dict:
    """Run the pipeline into `out`; returns the summary (also OUT/summary.json). curve_episodes: episodes (the
    first evaluation seeds) run on each intermediate checkpoint for the learning curve (0 = none); comparisons:
    rows (policies.report.comparison_row) for the report's comparison table, or a callable returning them when
    the report is written (e.g. reading a file that runs alongside fill); this run's row is added; follower: the
    arms the demos are recorded and the policy evaluated on (its checkpoint names them: PolicyAgent.env_kwargs)."""
    import os

    from policies.agents import PolicyAgent
    from policies.evaluate import ENVS, evaluate
    from policies.report import comparison_row, write_report
    from policies.train import PRESETS, train

    if eval_seed < demos:
        raise ValueError(f"eval_seed: {eval_seed} overlaps the demonstrations' seeds 0..{demos - 1}")
    envs = envs or ENVS
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if preset not in PRESETS:
        raise ValueError(f"preset: {preset!r} is not one of {', '.join(PRESETS)}")
    p = PRESETS[preset]
    cameras = tuple(p.get("cameras", ())) if p["inputs"] == "images" else ()
    demo = record_demos(task, demos, out / "data", master, cameras, p.get("image_size", (240, 320)),
                        p.get("fps", 50), follower)
    run_dir = out / "train"
    resume = (run_dir / "checkpoints" / "last").exists()
    trained = train(
        None if resume else out / "data", policy, preset, steps, run_dir, resume, threads=threads, workers=workers
    )
    load_avg = os.getloadavg()[0]
    t0 = time.perf_counter()
    seeds = [eval_seed + i for i in range(eval_episodes)]
    curve = checkpoint_success(run_dir, task, seeds[:curve_episodes], envs) if curve_episodes else []
    agent = PolicyAgent(trained.checkpoint)
    result = evaluate(agent, task, seeds=seeds, videos=videos, video_dir=out / "videos", envs=envs)
    (out / "eval.json").write_text(json.dumps(result.to_dict(), indent=2))
    summary = {
        "demos": demo["episodes"],
        "train_steps": trained.steps,
        "train_minutes": trained.minutes,
        "eval_episodes": result.episodes,
        "success_rate": result.success_rate,
        "ci95": list(result.ci95),
        "failures": result.failures,  # failed episodes by the phase they ended in
        "task": task,
        "follower": follower,
        "policy": policy,
        "preset": preset,
        "demo_source": f"scripted operator, master={demo['master']}",
        "demo_success": demo["success_rate"],
        "record_minutes": demo["minutes"],
        "eval_minutes": (time.perf_counter() - t0) / 60.0,
        "eval_envs": envs,
        "load_avg": load_avg,
        "success_curve": [*curve, (trained.steps, result.success_rate)],
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    arms = "" if follower == "seed" else f", follower={follower}"
    row = comparison_row(f"{task} {policy}/{preset}, master={master}{arms}, {trained.steps} steps (this run)",
                         sum(result.successes), result.episodes, trained.minutes, load_avg)
    rows = comparisons() if callable(comparisons) else comparisons
    write_report(out, summary, trained.curve, result, [*rows, row])
    return summary
