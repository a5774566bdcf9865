"""The robust setting's registered runs, one at a time: train or resume each, ship it, and
judge it beside the next run's training → models/policies, docs/.

    python analysis/robust_queue.py [--dry-run]     # the queue, from where it stands
    python analysis/robust_queue.py --judge NAME    # one shipped run's judge alone

QUEUE is the order docs/evaluation.md registers (each reordering written there first, with its
reason), listed there once, with where each item stands, by the block ``robust-queue``; the
loop reads it afresh from this file before each item, so an edit lands at the next item. An
item whose 8 M policy is shipped is not trained again; one with a checkpoint in runs/NAME
resumes from it; one carried in models/resume/NAME (analysis/ship_run.py --carry) is copied to
runs/NAME and resumes; otherwise it starts (`ferl train --config CONFIG --seed SEED --out
runs/NAME`, its log in runs/NAME.log). A finished run is shipped and judged in the background
while the next one trains, one judge at a time (JUDGE's steps, each script measuring only what
its cache lacks, so a judge cut off goes on where it stopped); runs/judge_NAME.done marks a
finished judge. runs/ is not in git: after a restart the queue starts again from the shipped
files, the carries and whatever runs/ kept. Training gets OMP_NUM_THREADS=1 (its workers are
processes) and the caller's environment otherwise.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).parents[1]
RUNS = ROOT / "runs"
# (run and policy name, config, seed) in the registered order (docs/evaluation.md).
QUEUE = [
    ("ferl_varied_v2_robust_starts_s1", "configs/ferl_varied_robust_starts.yaml", 1),
    ("ferl_fixed_v2_robust_fixed_frictions_s1", "configs/ferl_fixed_robust_frictions.yaml", 1),
    ("ferl_varied_v2_robust_long_s1", "configs/ferl_varied_robust_long.yaml", 1),
    ("ferl_varied_v2_robust_noise_s0", "configs/ferl_varied_robust_noise.yaml", 0),
    ("ferl_varied_v2_robust_capped_s0", "configs/ferl_varied_robust_capped.yaml", 0),
    ("ferl_varied_v2_robust_capped_s1", "configs/ferl_varied_robust_capped.yaml", 1),
    ("ferl_fixed_v2_robust_fixed_starts_frictions_s0",
     "configs/ferl_fixed_robust_starts_frictions.yaml", 0),
    ("ferl_varied_v2_robust_mlagents_s0", "configs/ferl_varied_robust_mlagents.yaml", 0),
    ("ferl_fixed_v2_robust_fixed_starts_frictions_s1",
     "configs/ferl_fixed_robust_starts_frictions.yaml", 1),
    ("ferl_varied_v2_robust_mlagents_adam_s0", "configs/ferl_varied_robust_mlagents_adam.yaml",
     0),
    ("ferl_varied_v2_robust_mlagents_adam_s1", "configs/ferl_varied_robust_mlagents_adam.yaml",
     1),
    ("ferl_fixed_v2_robust_fixed_mlagents_adam_s0",
     "configs/ferl_fixed_robust_mlagents_adam.yaml", 0),
    ("ferl_fixed_v2_robust_fixed_mlagents_adam_s1",
     "configs/ferl_fixed_robust_mlagents_adam.yaml", 1),
    ("ferl_fixed_v2_robust_fixed_long_s1", "configs/ferl_fixed_robust_long.yaml", 1),
    ("ferl_fixed_v2_robust_fixed_noise_s0", "configs/ferl_fixed_robust_noise.yaml", 0),
    ("ferl_fixed_v2_robust_fixed_noise_s1", "configs/ferl_fixed_robust_noise.yaml", 1),
    ("ferl_fixed_v2_robust_fixed_capped_s0", "configs/ferl_fixed_robust_capped.yaml", 0),
    ("ferl_fixed_v2_robust_fixed_capped_s1", "configs/ferl_fixed_robust_capped.yaml", 1),
    ("ferl_fixed_v2_robust_fixed_horizon_s1", "configs/ferl_fixed_robust_horizon.yaml", 1),
    ("ferl_fixed_v2_robust_fixed_step_s0", "configs/ferl_fixed_robust_step.yaml", 0),
    ("ferl_varied_v2_robust_step_s1", "configs/ferl_varied_robust_step.yaml", 1),
    ("ferl_fixed_v2_robust_fixed_step_s1", "configs/ferl_fixed_robust_step.yaml", 1),
]


def judge_steps(name: str, runs: Path = RUNS) -> list[list[str]]:
    """The judge of a shipped run, in order: its optimizer's regime while its run folder keeps
    a checkpoint (analysis/adam_regime.py; runs/ is not in git), the robust criteria (the new
    policy's missing pieces), its evaluation rows (2.4 M and 8 M), its falls, the friction
    study for a K policy, the speed-cap check for an L policy, the action-noise and
    action-bounds checks for an M, N or O policy, the gait dynamics of new walking and running
    gaits, the seed spread, and every block rewritten from the caches."""
    py = [sys.executable]
    steps = [py + ["analysis/adam_regime.py", f"runs/{name}"]] \
        if (runs / name / "checkpoints").is_dir() else []
    steps += [py + ["analysis/robust.py", "--workers", "2"],
             py + ["analysis/evaluation_table.py", "--only", f"{name}*", "--missing",
                   "--processes", "2"],
             py + ["analysis/falls.py", f"{name}_8M"]]
    if "_frictions_" in name:
        steps.append(py + ["analysis/friction.py"])
    if "_capped_" in name:
        steps.append(py + ["analysis/speed_cap.py"])
    if "_noise_" in name or "_mlagents_" in name:
        # the shipped M, N and O policies they lack: falls with its noise, its means at bounds
        steps += [py + ["analysis/action_noise.py"], py + ["analysis/action_bounds.py"]]
    return steps + [py + ["analysis/gait_dynamics.py"], py + ["analysis/seed_spread.py"],
                    py + ["analysis/doc_blocks.py"]]


def read_queue(path: Path = Path(__file__)) -> list[tuple[str, str, int]]:
    """QUEUE as the file says it now (its literal, parsed, never run): the loop reads it
    before each item, so a registration that adds or moves items takes effect at the next
    item without stopping the run in progress."""
    import ast

    for node in ast.parse(Path(path).read_text()).body:
        if isinstance(node, ast.Assign) and [getattr(t, "id", None) for t in node.targets] \
                == ["QUEUE"]:
            return [tuple(item) for item in ast.literal_eval(node.value)]
    raise SystemExit(f"{path}: no QUEUE = [...] literal")


def next_item(queue: list[tuple[str, str, int]], handled: set[str]):
    """The first item of the queue this process has not handled yet (None: the queue's end)."""
    return next((item for item in queue if item[0] not in handled), None)


def _checkpoint(run: Path) -> bool:
    return (run / "checkpoints" / "latest.json").is_file()


def _judged(name: str, root: Path) -> bool:
    """Whether the judge's caches hold the shipped policy: the robust criteria measured from
    rest, its evaluation and its falls (a judge cut off later, e.g. in the seed spread, is
    cheap to run again)."""
    import json

    figures = root / "docs" / "figures"

    def cache(file):
        path = figures / file
        return json.loads(path.read_text()) if path.is_file() else {}

    return ("blocks" in cache("robust.json").get(f"{name}_8M", {})
            and f"{name}_8M|nominal" in cache("evaluation.json")
            and f"{name}_8M" in cache("falls.json"))


def state(name: str, root: Path = ROOT, *, runs: bool = True) -> str:
    """Where an item stands: "judged", "shipped" (its judge to run), "finished" (trained, to
    ship), "resume" (runs/NAME has a checkpoint), "carried" (models/resume/NAME) or "start";
    with ``runs=False`` only from what git holds (runs/ is not in git)."""
    out = root / "runs"
    if (root / "models" / "policies" / f"{name}_8M.pt").is_file():
        done = _judged(name, root) or (runs and (out / f"judge_{name}.done").is_file())
        return "judged" if done else "shipped"
    if runs and (out / name / "policy.pt").is_file():
        return "finished"
    if runs and _checkpoint(out / name):
        return "resume"
    if (root / "models" / "resume" / name).is_dir():
        return "carried"
    return "start"


SHARED = {"judged": "judged", "shipped": "shipped, its judge to run",
          "carried": "carried (models/resume), to resume", "start": "to train"}


def shared_state(name: str, root: Path = ROOT) -> str:
    """Where an item stands in what git holds (runs/ left out: what a clone sees)."""
    return SHARED[state(name, root, runs=False)]


def table(queue: list[tuple[str, str, int]] | None = None, root: Path = ROOT) -> str:
    """The block ``robust-queue`` of docs/evaluation.md: QUEUE's order and where each item
    stands in git, the one place the order is listed (the registrations say why)."""
    lines = ["| # | run (its policy: RUN_8M) | config | seed | stands |", "|---|---|---|---|---|"]
    for k, (name, config, seed) in enumerate(read_queue() if queue is None else queue, 1):
        lines.append(f"| {k} | {name} | `{config}` | {seed} | {shared_state(name, root)} |")
    return "\n".join(lines)


def train_command(name: str, config: str, seed: int, how: str) -> list[str]:
    ferl = [sys.executable, "-m", "ferl_drake.cli", "train"]  # the ferl of this Python
    if how in ("resume", "carried"):
        return ferl + ["--resume", f"runs/{name}", "--no-progress"]
    return ferl + ["--config", config, "--seed", str(seed), "--out", f"runs/{name}",
                   "--no-progress"]


def judge(name: str) -> None:
    """Run a shipped policy's judge steps in order; mark it done. While it runs,
    runs/judge_NAME.pid names its process, so a queue started meanwhile does not judge again."""
    pid = RUNS / f"judge_{name}.pid"
    pid.write_text(str(os.getpid()))
    try:
        for cmd in judge_steps(name):
            print("judge:", " ".join(cmd[1:]), flush=True)
            subprocess.run(cmd, cwd=ROOT, check=True,
                           env={**os.environ, "OMP_NUM_THREADS": "1"})
        (RUNS / f"judge_{name}.done").touch()
    finally:
        pid.unlink(missing_ok=True)


def running_judge(name: str, runs: Path = RUNS) -> int | None:
    """The process id of a judge of `name` still running (its runs/judge_NAME.pid, a live
    process whose command line names the judge), else None."""
    try:
        pid = int((runs / f"judge_{name}.pid").read_text())
        cmdline = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except (OSError, ValueError):
        return None
    return pid if b"--judge" in cmdline and name.encode() in cmdline else None


def _alive(pid: int) -> bool:
    """Whether the process `pid` runs (an ended one not yet reaped, a zombie, does not)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rindex(")") + 2:].split()[0] != "Z"


def _wait_for(pid: int, poll: float = 30.0) -> None:
    """Until the process `pid` (not this one's child) has ended."""
    import time

    while _alive(pid):
        time.sleep(poll)


def _background_judge(name: str) -> subprocess.Popen:
    log = open(RUNS / f"judge_{name}.log", "a")
    return subprocess.Popen([sys.executable, __file__, "--judge", name], cwd=ROOT, stdout=log,
                            stderr=subprocess.STDOUT)


def _check_configs(queue) -> None:
    for name, config, _ in queue:
        if not (ROOT / config).is_file():
            raise SystemExit(f"queue item {name}: no config {config}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dry-run", action="store_true", help="say where each item stands")
    ap.add_argument("--judge", metavar="NAME", help="judge one shipped run and stop")
    args = ap.parse_args()
    if args.judge:
        if state(args.judge) not in ("shipped", "judged"):
            raise SystemExit(f"--judge {args.judge}: no shipped models/policies/"
                             f"{args.judge}_8M.pt")
        judge(args.judge)
        return
    _check_configs(QUEUE)
    if args.dry_run:
        for name, config, seed in QUEUE:
            print(f"{state(name):9s} {name} ({config}, seed {seed})")
        return
    RUNS.mkdir(exist_ok=True)
    judging: subprocess.Popen | None = None
    elsewhere: list[int] = []  # judges an earlier queue started, still running
    handled: set[str] = set()
    while (item := next_item(queue := read_queue(), handled)) is not None:
        _check_configs(queue)
        name, config, seed = item
        handled.add(name)
        how = state(name)
        if how == "carried":
            shutil.copytree(ROOT / "models" / "resume" / name, RUNS / name)
        if how == "start" and (RUNS / name).exists():
            raise SystemExit(f"runs/{name} exists without a checkpoint to resume: move it "
                             "aside (its log says why it stopped) and run the queue again")
        if how in ("start", "resume", "carried"):
            print(f"train {name} ({how})", flush=True)
            with open(RUNS / f"{name}.log", "a") as log:
                subprocess.run(train_command(name, config, seed, how), cwd=ROOT, check=True,
                               stdout=log, stderr=subprocess.STDOUT,
                               env={**os.environ, "OMP_NUM_THREADS": "1"})
            how = "finished"
        if how == "shipped" and (pid := running_judge(name)) is not None:
            print(f"judge {name} already running (pid {pid})", flush=True)
            elsewhere.append(pid)
            continue
        if how in ("finished", "shipped"):
            # one judge at a time, and shipping rewrites the caches a judge writes too
            if judging is not None and judging.wait():
                print(f"a judge failed (rc {judging.returncode}): see its log", flush=True)
            for pid in elsewhere:
                _wait_for(pid)
            elsewhere.clear()
            if how == "finished":
                subprocess.run([sys.executable, "analysis/ship_run.py", f"runs/{name}", name],
                               cwd=ROOT, check=True)
            print(f"judge {name} (runs/judge_{name}.log)", flush=True)
            judging = _background_judge(name)
    if judging is not None and judging.wait():
        print(f"the last judge failed (rc {judging.returncode}): see its log", flush=True)


if __name__ == "__main__":
    main()
