"""Case × seed sweeps of training runs as Ray Tune trials, resumable, with a summary table.

    ferl sweep --cases rl ferl_fixed ferl_varied --seeds 0 1 2 --out runs/sweep
    ferl sweep --resume runs/sweep             # after a kill: finished trials stay finished
    ferl sweep ... --address ray://head:10001  # an existing Ray cluster instead of local Ray
    ferl sweep --carry models/resume/sweep --resume runs/sweep   # what another machine needs

Each trial is an ordinary run folder (OUT/<case>_s<seed>) made by `train` and continued by
`resume`, so `ferl train --resume OUT/<case>_s<seed>` works on it too; the run folders, not
Ray's own state, say what is done: a resumed sweep never reads Ray's experiment state (its
tuner.pkl is a pickle, and no file this project reads may run code). A trial asks Ray for as
many CPUs as its env processes, so local Ray on 2 cores runs one Table-1 trial at a time and
never oversubscribes them. Only plain data (the config as a dict, paths) crosses to the trial;
every pydrake object is built inside it.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
import time
from pathlib import Path

from ferl_drake import atomic
from ferl_drake.control.policy import PolicyFile, PolicyFileError
from ferl_drake.diagram import CASES
from ferl_drake.resources import case_config
from ferl_drake.training.checkpoint import CheckpointError, find_checkpoint, step_folder
from ferl_drake.training.config import TrainConfig, from_dict, load_config
from ferl_drake.training.train import TrainError, resume, train

SPEC = "sweep.json"
SCHEMA = "ferl_drake.sweep.v1"


class SweepError(TrainError):
    """A sweep cannot start or resume (bad cases or seeds, a foreign folder, Ray missing)."""


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """What a sweep trains: every case × seed, each from its case's config plus `changes`."""

    cases: tuple[str, ...]
    seeds: tuple[int, ...]
    changes: dict = dataclasses.field(default_factory=dict)  # config keys, as `--set` takes
    config_dir: str | None = None  # configs/<case>.yaml there; None: the shipped configs

    def __post_init__(self):
        if not self.cases or any(c not in CASES for c in self.cases):
            raise SweepError(f"cases must be some of {list(CASES)}, got {list(self.cases)}")
        if not self.seeds or any(not (isinstance(s, int) and not isinstance(s, bool)
                                      and 0 <= s < 2**31) for s in self.seeds):
            raise SweepError(f"seeds must be whole numbers >= 0, got {list(self.seeds)}")
        if len(set(self.cases)) != len(self.cases) or len(set(self.seeds)) != len(self.seeds):
            raise SweepError("cases and seeds must not repeat")
        if self.config_dir is not None:
            missing = [c for c in self.cases
                       if not (Path(self.config_dir) / f"{c}.yaml").is_file()]
            if missing:
                raise SweepError(f"config folder {self.config_dir} has no "
                                 f"{', '.join(c + '.yaml' for c in missing)}")

    def config(self, case: str, seed: int) -> TrainConfig:
        path = Path(self.config_dir) / f"{case}.yaml" if self.config_dir else \
            case_config(case)
        base = load_config(path)
        return base.replace(case=case, seed=seed, **self.changes)  # validated here

    def trials(self) -> list[tuple[str, int]]:
        return [(c, s) for c in self.cases for s in self.seeds]

    def to_dict(self) -> dict:
        return {"schema": SCHEMA, "cases": list(self.cases), "seeds": list(self.seeds),
                "changes": self.changes, "config_dir": self.config_dir}

    @classmethod
    def from_dict(cls, d: dict) -> SweepSpec:
        if not isinstance(d, dict) or d.get("schema") != SCHEMA:
            raise SweepError(f"not a {SCHEMA} sweep spec")
        return cls(tuple(d["cases"]), tuple(d["seeds"]), dict(d.get("changes") or {}),
                   d.get("config_dir"))


def trial_name(case: str, seed: int) -> str:
    return f"{case}_s{seed}"


def trial_status(run: Path, max_steps: int) -> tuple[str, int]:
    """('done' | 'resumable' | 'new', steps of the newest intact checkpoint).

    A run whose exported policy.pt records ≥ max_steps is done without its checkpoints, so a
    sweep carried to another machine needs only the finished runs' small files."""
    if not (run / "config.yaml").is_file():
        return "new", 0
    policy = run / "policy.pt"
    if policy.is_file():
        try:
            steps = int(PolicyFile.load(policy).meta.get("timesteps", 0))
        except (PolicyFileError, TypeError, ValueError):
            steps = 0
        if steps >= max_steps:
            return "done", steps
    try:
        _, state, _ = find_checkpoint(run)
    except CheckpointError:
        return "new", 0
    steps = int(state["timesteps"])
    done = steps >= max_steps and (run / "policy.pt").is_file()
    return ("done" if done else "resumable"), steps


def run_trial(params: dict) -> dict:
    """One trial, in a Ray worker: new, resumed or already done; returns its summary row.

    A run folder killed before its first checkpoint holds nothing to resume; it is moved aside
    (RUN.aborted-<time>), not deleted, and the run starts again."""
    run = Path(params["run"])
    config = from_dict(params["config"])
    status, _ = trial_status(run, config.max_steps)
    report = params.get("on_update")
    if status == "resumable":
        resume(run, progress=False, command=params.get("command"), on_update=report,
               quiet=True)
    elif status == "new":
        if run.exists():
            run.rename(run.with_name(f"{run.name}.aborted-{time.strftime('%Y%m%d-%H%M%S')}"))
        train(config, run, progress=False, command=params.get("command"), on_update=report,
              quiet=True)
    return summary_row(run, config)


def summary_row(run: Path, config: TrainConfig) -> dict:
    """Case, seed, status, steps, last curve row (mean return, episode length) and rate."""
    import csv

    status, steps = trial_status(run, config.max_steps)
    row = {"trial": run.name, "case": config.case, "seed": config.seed, "status": status,
           "steps": steps, "max_steps": config.max_steps, "mean_return": math.nan,
           "mean_length": math.nan, "mean_vx": math.nan, "wall_time_s": math.nan,
           "steps_per_s": math.nan}
    curves = run / "curves.csv"
    if curves.is_file():
        with open(curves, newline="") as f:
            rows = list(csv.DictReader(f))
        if rows:
            last = rows[-1]
            row.update(mean_return=float(last["ep_rew_mean"]),
                       mean_length=float(last["ep_len_mean"]),
                       mean_vx=float(last["ep_vx_mean"]),
                       wall_time_s=float(last["wall_time_s"]),
                       steps_per_s=int(last["timesteps"]) / max(float(last["wall_time_s"]),
                                                                1e-9))
    return row


def _ray_trial_name(trial) -> str:
    """A Tune trial's name and folder: its run folder's (rl_s0, …), also in Ray's table."""
    return trial_name(trial.config["trial"]["case"], trial.config["trial"]["seed"])


def _tune_trial(space: dict) -> None:
    from ray import tune

    def on_update(row):  # each PPO update, so Tune's table shows a running trial's progress
        tune.report({"timesteps": row["timesteps"], "mean_return": row["ep_rew_mean"],
                     "mean_length": row["ep_len_mean"], "mean_vx": row["ep_vx_mean"],
                     "steps_per_s": row["steps_per_s"]})

    tune.report(run_trial({**space["trial"], "on_update": on_update}))


def _cpus(config: TrainConfig, cpus_per_trial: int | None) -> int:
    return int(cpus_per_trial or max(config.runtime.env_processes, 1))


def load_spec(out: Path) -> SweepSpec:
    """The spec a sweep folder was started with (its sweep.json, checked)."""
    spec_path = Path(out) / SPEC
    if not spec_path.is_file():
        raise SweepError(f"{out} is not a sweep folder (no {SPEC})")
    try:
        return SweepSpec.from_dict(json.loads(spec_path.read_text()))
    except (ValueError, KeyError, TypeError) as e:
        raise SweepError(f"{spec_path} is not a valid sweep spec: {e}") from None


SMALL_FILES = ("config.yaml", "run.json", "curves.csv")


def carry(out: str | Path, dest: str | Path, keep_steps: tuple[int, ...] = ()) -> list[dict]:
    """Copies what resuming sweep OUT on another machine needs into DEST (a folder to commit):
    the spec; every started trial's config, run record and curves; a finished trial's
    policy.pt instead of its checkpoints; an unfinished trial's newest intact checkpoint (with
    the pointer to it) and those of `keep_steps` it has (e.g. the step an early policy is
    exported from). DEST may hold an earlier carry of the same sweep: each trial is replaced.
    Returns a row per trial: trial, status, steps, checkpoints carried."""
    import shutil

    out, dest = Path(out), Path(dest)
    spec = load_spec(out)
    if (dest / SPEC).is_file() and load_spec(dest) != spec:
        raise SweepError(f"{dest} holds another sweep's carry; choose an empty folder")
    if dest.exists() and not (dest / SPEC).is_file() and any(dest.iterdir()):
        raise SweepError(f"{dest} is not empty and not a carry of {out}")
    rows = []
    staged = []
    for case, seed in spec.trials():
        name = trial_name(case, seed)
        run = out / name
        status, steps = trial_status(run, spec.config(case, seed).max_steps)
        row = {"trial": name, "status": status, "steps": steps, "checkpoints": []}
        rows.append(row)
        if status == "new":
            continue  # a resume starts it from nothing anyway
        tmp = dest / f".{name}.carry"
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        for f in SMALL_FILES + (("policy.pt",) if status == "done" else ()):
            if (run / f).is_file():
                shutil.copy2(run / f, tmp / f)
        if status == "resumable":
            folder, state, _ = find_checkpoint(run, repair=False)
            keep = {folder} | {step_folder(run / "checkpoints", k) for k in keep_steps}
            for k in sorted(keep):
                if k.is_dir():
                    shutil.copytree(k, tmp / "checkpoints" / k.name)
                    row["checkpoints"].append(k.name)
            atomic.write_json(tmp / "checkpoints" / "latest.json",
                              {"dir": folder.name, "timesteps": state["timesteps"]})
        staged.append((tmp, dest / name))
    for tmp, final in staged:  # every copy made before any carried trial is replaced
        shutil.rmtree(final, ignore_errors=True)
        tmp.rename(final)
    atomic.write_json(dest / SPEC, spec.to_dict())
    return rows


def sweep(spec: SweepSpec, out: str | Path, *, address: str | None = None,
          cpus_per_trial: int | None = None, resume_sweep: bool = False) -> list[dict]:
    """Runs (or resumes) every trial of `spec` under OUT; writes OUT/summary.{json,md}."""
    out = Path(out).resolve()
    spec_path = out / SPEC
    if resume_sweep:
        spec = load_spec(out)
    elif out.exists():
        raise SweepError(f"sweep folder {out} exists; continue it with `ferl sweep --resume "
                         f"{out}` or choose another --out")
    configs = {t: spec.config(*t) for t in spec.trials()}  # every config checked first
    for c in configs.values():
        if c.max_steps < c.hyperparameters.buffer_size:
            raise SweepError(f"max_steps {c.max_steps:,} is less than one PPO rollout "
                             f"(hyperparameters.buffer_size {c.hyperparameters.buffer_size:,}): "
                             f"each trial would train {c.hyperparameters.buffer_size:,}")
    try:
        import ray
        from ray import tune
    except ImportError:
        raise SweepError("ferl sweep needs Ray Tune: pip install 'ray[tune]'") from None
    if not resume_sweep:
        out.mkdir(parents=True)
        atomic.write_json(spec_path, spec.to_dict())
    cpus = max(_cpus(c, cpus_per_trial) for c in configs.values())
    if address is None and cpus > (os.cpu_count() or 1):
        raise SweepError(f"a trial needs {cpus} CPUs, this machine has {os.cpu_count()}: "
                         f"lower runtime.env_processes or --cpus-per-trial")
    pending = [t for t, c in configs.items()
               if trial_status(out / trial_name(*t), c.max_steps)[0] != "done"]
    if pending:
        print(f"{len(pending)} trial(s) to run: {', '.join(trial_name(*t) for t in pending)}; "
              f"TensorBoard of every run: tensorboard --logdir {out} (each run's tb/)",
              flush=True)
        ray.init(address=address, include_dashboard=False, log_to_driver=True,
                 **({} if address else {"num_cpus": os.cpu_count()}))
        try:
            grid = [{"case": c, "seed": s, "run": str(out / trial_name(c, s)),
                     "command": list(sys.argv),
                     "config": configs[(c, s)].to_dict()} for c, s in pending]
            tuner = tune.Tuner(
                tune.with_resources(_tune_trial, {"cpu": cpus}),
                param_space={"trial": tune.grid_search(grid)},
                tune_config=tune.TuneConfig(trial_name_creator=_ray_trial_name,
                                            trial_dirname_creator=_ray_trial_name),
                run_config=tune.RunConfig(name="tune", storage_path=str(out), verbose=1,
                                          failure_config=tune.FailureConfig(max_failures=1)),
            )
            results = tuner.fit()
        finally:
            ray.shutdown()
        errors = [r.error for r in results if r.error is not None]
    else:
        errors = []
    rows = [summary_row(out / trial_name(*t), c) for t, c in configs.items()]
    write_summary(out, rows)
    if errors:
        raise SweepError(f"{len(errors)} trial(s) failed; first: {errors[0]}")
    return rows


def write_summary(out: Path, rows: list[dict]) -> None:
    """OUT/summary.json (strict JSON: a trial with no curve yet has null figures) and
    OUT/summary.md (a dash for them), the table also printed."""
    atomic.write_json(out / "summary.json", rows, strict=True)

    def cell(x: float, spec: str) -> str:
        return format(x, spec) if math.isfinite(x) else "—"

    lines = ["| trial | status | steps | mean return | mean length | mean v_x (m/s) | steps/s |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['trial']} | {r['status']} | {r['steps']:,} / {r['max_steps']:,} | "
                     f"{cell(r['mean_return'], '.0f')} | {cell(r['mean_length'], '.0f')} | "
                     f"{cell(r['mean_vx'], '.2f')} | {cell(r['steps_per_s'], '.0f')} |")
    atomic.write_text(out / "summary.md", "\n".join(lines) + "\n")
    print("\n".join(lines), flush=True)
