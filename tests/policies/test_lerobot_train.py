"""`cdpr train` scales like lerobot-train: safe under torchrun (the main process prepares the dataset view) and
forwards lerobot-style `--policy.*` overrides to the policy config."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

BIN = Path(sys.executable).parent


def test_torchrun_two_processes_train_with_policy_overrides(tmp_path):
    env = {**os.environ, "MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "egl", "HF_HUB_OFFLINE": "1", "OMP_NUM_THREADS": "1"}
    root = tmp_path / "pp"  # a head camera the state-based preset drops: the run trains on a dataset view
    subprocess.run([str(BIN / "cdpr"), "record", "--task", "pick_place", "--episodes", "1", "--root", str(root),
                    "--master", "none", "--max-steps", "8", "--image-size", "48x64"], env=env, check=True,
                   capture_output=True, timeout=240)
    out = tmp_path / "run"
    proc = subprocess.run([str(BIN / "torchrun"), "--nproc_per_node", "2", str(BIN / "cdpr"), "train", "--root",
                           str(root), "--steps", "2", "--batch-size", "2", "--out", str(out), "--",
                           "--policy.dim_model=32", "--policy.n_heads=2", "--policy.dim_feedforward=64"],
                          env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-6000:]
    assert "Effective batch size: 2 x 2 = 4" in proc.stderr + proc.stdout
    config = json.loads((out / "checkpoints" / "last" / "pretrained_model" / "config.json").read_text())
    assert (config["dim_model"], config["n_heads"], config["dim_feedforward"]) == (32, 2, 64)
    assert (tmp_path / "run.dataset" / "meta" / "info.json").is_file()


def test_a_bad_policy_override_is_a_one_line_error(tmp_path):
    from cdpr_gym.cli import main as cdpr

    root = tmp_path / "pp"
    (root / "meta").mkdir(parents=True)
    (root / "meta" / "info.json").write_text("{}")
    assert cdpr(["train", "--root", str(root), "--", "--policy.no_such_field=1"]) == 2
    assert cdpr(["train", "--root", str(root), "--", "--dataset.root=x"]) == 2
