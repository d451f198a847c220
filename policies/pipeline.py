"""End to end: record scripted demos through the recorder → train a lerobot policy → evaluate → report.

    summary = run_pipeline("pick_place", demos=50, preset="cpu", out="runs/pp50")

OUT/data is the dataset (scripted operator on the simulated master by default, state only for the cpu preset,
head camera for gpu), OUT/train the training run, OUT/eval.json the evaluation, OUT/videos a few episodes,
OUT/report.md + report.png the report. Evaluation seeds start at `eval_seed` (default 1000), away from the
demos' seeds 0..N-1, so the policy is scored on layouts it never saw. Re-running with the same OUT reuses a
complete dataset and resumes the training run.
"""

from __future__ import annotations

import json
import time
from pathlib import Path


def record_demos(task: str, demos: int, root: Path, master: str = "sim", cameras: tuple[str, ...] = ()) -> dict:
    """Record `demos` scripted episodes with the recorder (seeds 0..N-1), or reuse a complete dataset at `root`;
    returns {"episodes", "success_rate", "minutes", "master"}."""
    from policies.experts import make_expert
    from recorder.dataset import read_episode_metadata
    from recorder.session import RecordConfig, record

    meta = read_episode_metadata(root)
    t0 = time.perf_counter()
    if not meta:
        record(RecordConfig(task=task, root=root, episodes=demos, master=master, operator="scripted", cameras=cameras,
                            expert_factory=make_expert))
        meta = read_episode_metadata(root)
    elif len(meta) != demos:
        raise ValueError(f"out: {root} holds {len(meta)} episodes, not {demos}; choose another --out")
    return {
        "episodes": len(meta),
        "success_rate": sum(bool(m["success"]) for m in meta) / len(meta),
        "minutes": (time.perf_counter() - t0) / 60.0,
        "master": master,
    }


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
) -> dict:
    """Run the pipeline into `out`; returns the summary (also OUT/summary.json)."""
    from policies.agents import PolicyAgent
    from policies.evaluate import evaluate
    from policies.report import write_report
    from policies.train import train

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cameras = () if preset == "cpu" else ("head",)
    demo = record_demos(task, demos, out / "data", master, cameras)
    run_dir = out / "train"
    resume = (run_dir / "checkpoints" / "last").exists()
    trained = train(
        None if resume else out / "data", policy, preset, steps, run_dir, resume, threads=threads, workers=workers
    )
    agent = PolicyAgent(trained.checkpoint)
    result = evaluate(agent, task, eval_episodes, seed=eval_seed, videos=videos, video_dir=out / "videos")
    (out / "eval.json").write_text(json.dumps(result.to_dict(), indent=2))
    summary = {
        "demos": demo["episodes"],
        "train_steps": trained.steps,
        "train_minutes": trained.minutes,
        "eval_episodes": result.episodes,
        "success_rate": result.success_rate,
        "ci95": list(result.ci95),
        "task": task,
        "policy": policy,
        "preset": preset,
        "demo_source": f"scripted operator, master={demo['master']}",
        "demo_success": demo["success_rate"],
        "record_minutes": demo["minutes"],
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    write_report(out, summary, trained.curve, result)
    return summary
