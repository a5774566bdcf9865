"""How much of Adam's step its ε leaves to the gradient's scale, from runs' checkpoints →
docs/training.md.

    python analysis/adam_regime.py [RUN ...]    # default: every runs/*/ with a checkpoint

Adam steps each parameter by lr · m̂ / (√v̂ + ε), m̂ and v̂ the bias-corrected running mean
and mean square of its gradient. Where √v̂ ≫ ε the step is blind to the gradient's scale;
where √v̂ ≲ ε it is about lr · m̂ / ε, plain SGD, and a loss k times smaller steps k times
less. The factor √v̂ / (√v̂ + ε) says which regime a parameter is in (1: scale-free, → 0:
SGD). Candidate N's loss (ML-Agents' surrogate and bonus, a mean over the D action
dimensions) gives the actor 1/D of SB3's gradient at the rollout's policy
(tests/test_fast.py); ML-Agents' own Adam (ε 1e-8, no gradient clip) would not see that,
this project's (SB3's ε 1e-5, its gradient-norm clip 0.5 over the actor and critic
together) may. Per run, its newest intact checkpoint's optimizer state, grouped: the actor's
hidden layers, its action head, its log-std, the critic. Cached per run in
docs/figures/adam_regime.json (runs/ is not in git: a run measured once stays); the block
``adam-regime``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

ROOT = Path(__file__).parents[1]
CACHE = ROOT / "docs" / "figures" / "adam_regime.json"
DOC = ROOT / "docs" / "training.md"
GROUPS = (("actor hidden", ("mlp_extractor.policy_net.",)), ("action head", ("action_net.",)),
          ("log-std", ("log_std",)), ("critic", ("mlp_extractor.value_net.", "value_net.")))


def group_of(name: str) -> str | None:
    for group, prefixes in GROUPS:
        if any(name.startswith(p) for p in prefixes):
            return group
    return None


def regime(payload: dict) -> dict:
    """Per group of an SB3 policy's parameters: the median √v̂ and the median factor
    √v̂ / (√v̂ + ε) over its entries, from a checkpoint payload's ``policy`` and ``optimizer``
    state dicts (one Adam group; its state indexed in the policy's parameter order)."""
    import torch

    names = [k for k, v in payload["policy"].items() if isinstance(v, torch.Tensor)
             and v.is_floating_point()]
    opt = payload.get("optimizer")
    if not isinstance(opt, dict) or len(opt.get("param_groups", ())) != 1:
        raise ValueError("the checkpoint has no single-group optimizer state")
    group = opt["param_groups"][0]
    eps, beta2 = float(group["eps"]), float(group["betas"][1])
    if sorted(group["params"]) != list(range(len(names))):
        raise ValueError(f"the optimizer holds {len(group['params'])} parameters, the policy "
                         f"{len(names)}")
    rms: dict[str, list[np.ndarray]] = {}
    for i, name in enumerate(names):
        st = opt["state"].get(i)
        if st is None:
            raise ValueError(f"no Adam state for {name} (no update yet?)")
        if tuple(st["exp_avg_sq"].shape) != tuple(payload["policy"][name].shape):
            raise ValueError(f"Adam state {i} does not match {name}'s shape")
        v_hat = st["exp_avg_sq"].double().numpy() / (1 - beta2 ** float(st["step"]))
        if (g := group_of(name)) is not None:
            rms.setdefault(g, []).append(np.sqrt(v_hat).ravel())
    # every parameter steps together: the last one's count is the optimizer's
    out = {"eps": eps, "updates": int(float(st["step"])) if names else 0, "groups": {}}
    for g, parts in rms.items():
        r = np.concatenate(parts)
        out["groups"][g] = {"median_rms": float(np.median(r)),
                            "factor": float(np.median(r / (r + eps))),
                            "below_eps": float(np.mean(r < eps))}
    return out


def measure(run: Path) -> dict:
    """A run's newest intact checkpoint: its steps, its config's PPO loss, its regime."""
    from ferl_drake.training.checkpoint import find_checkpoint, read_checkpoint
    from ferl_drake.training.config import load_config

    folder, _, _ = find_checkpoint(run, repair=False)
    state, payload, _ = read_checkpoint(folder)
    config = load_config(run / "config.yaml")
    return {"timesteps": int(state["timesteps"]), "case": config.case,
            "ppo_loss": config.hyperparameters.ppo_loss, **regime(payload)}


def table(results: dict) -> str:
    groups = [g for g, _ in GROUPS]
    lines = ["| run | case | PPO loss | steps | Adam ε | " + " | ".join(
        f"{g}: median √v̂ (factor)" for g in groups) + " |",
        "|---|---|---|---|---|" + "---|" * len(groups)]
    for name, r in results.items():
        cells = [f"{r['groups'][g]['median_rms']:.1e} ({r['groups'][g]['factor']:.2f})"
                 if g in r["groups"] else "—" for g in groups]
        lines.append(f"| {name} | {r['case']} | {r['ppo_loss']} | {r['timesteps']:,} | "
                     f"{r['eps']:.0e} | " + " | ".join(cells) + " |")
    lines += ["", "√v̂: the root of Adam's bias-corrected mean squared gradient, the median over "
              "a group's entries, at the run's newest checkpoint; factor: the median of "
              "√v̂ / (√v̂ + ε), 1 where Adam's step ignores the gradient's scale, near 0 where "
              "it is SGD's (lr · m̂ / ε)."]
    return "\n".join(lines)


def main():
    import json

    from ferl_drake import atomic
    from ferl_drake.figures import write_doc_blocks
    from ferl_drake.training.checkpoint import CheckpointError
    from ferl_drake.training.config import ConfigError

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="*", type=Path, help="run folders (default: runs/*/)")
    args = ap.parse_args()
    runs = args.runs or sorted(p for p in (ROOT / "runs").glob("*/")
                               if (p / "checkpoints").is_dir() and (p / "config.yaml").is_file())
    measured = {}
    for run in runs:  # every run read before anything is written
        if not (run / "config.yaml").is_file():
            raise SystemExit(f"adam_regime: {run} has no config.yaml (not a run folder)")
        try:
            measured[run.name] = measure(run)
        except (CheckpointError, ConfigError, ValueError) as e:
            raise SystemExit(f"adam_regime: {run}: {e}") from None
        print(run.name, measured[run.name], flush=True)
    results = json.loads(CACHE.read_text()) if CACHE.is_file() else {}
    results.update(measured)
    atomic.write_text(CACHE, json.dumps(results, indent=1, sort_keys=True) + "\n")
    block = table(dict(sorted(results.items())))
    write_doc_blocks(DOC, {"adam-regime": block})
    print(block)


if __name__ == "__main__":
    main()
