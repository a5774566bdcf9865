"""The `ferl` command line: demo, train (new or --resume), export, evaluate."""

from __future__ import annotations

import argparse
import math
import sys


def _whole(flag: str, minimum: int):
    """An argparse type: a finite whole number >= minimum (1e6 and 8e6 are accepted)."""

    def parse(text: str) -> int:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{flag} must be a number, got {text!r}") from None
        if not (math.isfinite(value) and value == int(value) and value >= minimum):
            raise argparse.ArgumentTypeError(
                f"{flag} must be a {'positive' if minimum > 0 else 'non-negative'} whole "
                f"number, got {text}")
        return int(value)

    return parse


_steps = _whole("--steps", 1)


def positive_seconds(flag: str, maximum: float = 3600.0):
    """An argparse type: seconds in (0, maximum]."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{flag} must be a number, got {text!r}") from None
        if not (math.isfinite(value) and 0 < value <= maximum):
            raise argparse.ArgumentTypeError(f"{flag} must be in (0, {maximum:g}] s, got {text}")
        return value

    return parse


class OneLineParser(argparse.ArgumentParser):
    """argparse whose usage errors are one line (`prog: error: ...`) and exit code 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    ap = OneLineParser(prog="ferl", description="ferl_drake command line")
    sub = ap.add_subparsers(dest="command", required=True)
    sub.add_parser("demo", help="feedforward-only simulations, hung and on the ground",
                   add_help=False)
    t = sub.add_parser("train", help="PPO training of one case (the paper's Table 1)")
    t.add_argument("--resume", metavar="RUN", help="continue RUN from its last checkpoint")
    t.add_argument("--config", help="YAML config (default: the shipped config of --case, "
                                    "configs/<case>.yaml, also in an installed package)")
    t.add_argument("--case", help="rl, ferl_fixed or ferl_varied (default: the config's, else "
                                  "ferl_varied)")
    t.add_argument("--steps", type=_steps, help="total env steps, e.g. 8e6")
    t.add_argument("--seed", type=_whole("--seed", 0),
                   help="training seed (default: the config's; envs are seeded seed..seed+15)")
    t.add_argument("--out", help="new run folder (must not exist)")
    t.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config key, e.g. runtime.n_envs=8 (repeatable)")
    t.add_argument("--no-progress", action="store_true", help="no progress bar")
    sub.add_parser("evaluate", help="deterministic episodes of a policy file", add_help=False)
    a = sub.add_parser("analyze", help="gait, limit cycle, pushes, figures, report.html")
    a.add_argument("policy", help="policy file (.pt) or a policy's manifest name")
    a.add_argument("--out", required=True, help="output folder")
    a.add_argument("--seconds", type=positive_seconds("--seconds"), default=10.0,
                   help="seconds of the analysed rollout (default 10)")
    a.add_argument("--run", help="the policy's run folder: adds its reward curve")
    a.add_argument("--no-push", action="store_true", help="skip the push study")
    a.add_argument("--no-limit-cycle", action="store_true", help="skip the return map")
    e = sub.add_parser("export", help="checkpoint → policy file; policy → torch.export")
    e.add_argument("checkpoint", help="a checkpoint folder (RUN/checkpoints/step_N), or a "
                                      "policy file with --format pt2")
    e.add_argument("out", help="file to write")
    e.add_argument("--format", choices=("policy", "pt2"), default="policy",
                   help="policy: the Drake policy file (.pt); pt2: the deterministic policy as "
                        "a torch.export program for other runtimes")
    w = sub.add_parser("sweep", help="case × seed training runs as Ray Tune trials")
    w.add_argument("--resume", metavar="SWEEP", help="continue SWEEP: finished trials stay, "
                                                     "the others resume or start")
    w.add_argument("--cases", nargs="+", help="rl ferl_fixed ferl_varied (default: all)")
    w.add_argument("--seeds", nargs="+", type=_whole("--seeds", 0), help="default: 0 1 2")
    w.add_argument("--out", help="new sweep folder (must not exist)")
    w.add_argument("--steps", type=_steps, help="total env steps per trial, e.g. 8e6")
    w.add_argument("--configs", help="folder of <case>.yaml configs (default: the shipped "
                                     "configs; a folder given must hold every case's)")
    w.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config key in every trial (repeatable)")
    w.add_argument("--address", help="an existing Ray cluster (default: local Ray)")
    w.add_argument("--cpus-per-trial", type=_whole("--cpus-per-trial", 1),
                   help="default: the config's runtime.env_processes")
    w.add_argument("--carry", metavar="DEST", help="with --resume SWEEP: copy what resuming "
                   "it on another machine needs into DEST (finished trials' policies, the "
                   "others' newest checkpoints) instead of training")
    w.add_argument("--keep-steps", nargs="+", type=_whole("--keep-steps", 1), default=[],
                   help="with --carry: also carry the checkpoints at these steps (e.g. "
                        "2457600, an early policy's)")
    m = sub.add_parser("migrate", help="rewrite v1 policy files in the safe v2 format")
    m.add_argument("files", nargs="+", help="policy files (.pt), rewritten in place")
    return ap


def _train(args) -> None:
    if args.resume:
        extra = [k for k in ("config", "case", "steps", "seed", "out") if getattr(args, k)]
        if extra or args.set:
            flags = ", ".join("--" + k for k in extra + (["set"] if args.set else []))
            raise SystemExit(f"ferl train: --resume continues the run's saved config; drop "
                             f"{flags}")
        from ferl_drake.training.train import resume

        resume(args.resume, progress=not args.no_progress)
        return
    if not args.out:
        raise SystemExit("ferl train: --out RUN_FOLDER is required for a new run")
    config = train_config(args)  # validated before torch and SB3 load: a bad flag answers at once
    from ferl_drake.training.train import train

    train(config, args.out, progress=not args.no_progress)


def train_config(args):
    """The config a new `ferl train` runs: --config, else the shipped config of --case (the one
    home of its settings), with --case, --steps, --seed and --set applied."""
    from ferl_drake.resources import case_config
    from ferl_drake.training.config import load_config

    config = load_config(args.config or case_config(args.case or "ferl_varied"))
    changes = {}
    if args.case:
        changes["case"] = args.case
    if args.steps:
        changes["max_steps"] = args.steps
    if args.seed is not None:
        changes["seed"] = args.seed
    changes.update(set_changes(args.set, "ferl train: --set"))
    return config.replace(**changes)


def set_changes(items: list[str], option: str) -> dict:
    """['runtime.n_envs=32', …] → config changes, each value a YAML scalar; `option` names
    the flag in the error."""
    from ferl_drake.training.config import ConfigError, parse_yaml

    changes = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"{option} needs KEY=VALUE, got {item!r}")
        try:
            changes[key] = parse_yaml(value, f"{option} {key}")
        except ConfigError as e:
            raise SystemExit(str(e)) from None
    return changes


def _sweep(args) -> None:
    from ferl_drake.diagram import CASES
    from ferl_drake.training.sweep import SweepSpec, sweep

    if args.carry or args.keep_steps:
        if not (args.carry and args.resume):
            raise SystemExit("ferl sweep: --carry DEST needs --resume SWEEP (the sweep to "
                             "carry); --keep-steps goes with --carry")
        from ferl_drake.training.sweep import carry

        for r in carry(args.resume, args.carry, tuple(args.keep_steps)):
            print(f"{r['trial']}: {r['status']} at {r['steps']:,} steps"
                  + (f", carried {', '.join(r['checkpoints'])}" if r["checkpoints"] else ""))
        print(f"carried to {args.carry}: `cp -r {args.carry} {args.resume}` and "
              f"`ferl sweep --resume {args.resume}` on the other machine")
        return
    if args.resume:
        extra = [k for k in ("cases", "seeds", "out", "steps") if getattr(args, k)]
        if extra or args.set:
            flags = ", ".join("--" + k for k in extra + (["set"] if args.set else []))
            raise SystemExit(f"ferl sweep: --resume continues the sweep's saved spec; drop "
                             f"{flags}")
        sweep(None, args.resume, address=args.address, cpus_per_trial=args.cpus_per_trial,
              resume_sweep=True)
        return
    if not args.out:
        raise SystemExit("ferl sweep: --out SWEEP_FOLDER is required for a new sweep")
    changes = set_changes(args.set, "ferl sweep: --set")
    if args.steps:
        changes["max_steps"] = args.steps
    spec = SweepSpec(tuple(args.cases or CASES), tuple(args.seeds or (0, 1, 2)), changes,
                     args.configs)
    sweep(spec, args.out, address=args.address, cpus_per_trial=args.cpus_per_trial)


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = _parser()
    args, rest = ap.parse_known_args(argv)
    if args.command in ("demo", "evaluate"):  # their own parsers take the rest
        from ferl_drake.control.policy import PolicyFileError

        if args.command == "demo":
            from ferl_drake.demo import main as run
        else:
            from ferl_drake.evaluation.evaluate import main as run
        try:
            run(rest)
        except (PolicyFileError, ValueError, OSError) as e:
            print(f"ferl {args.command}: {e}", file=sys.stderr)
            return 2
        return 0
    if rest:
        ap.error(f"unrecognized arguments: {' '.join(rest)}")
    # Light imports only: a bad flag is answered before torch loads. PolicyFileError and
    # ConfigError are ValueErrors, caught below as such.
    from ferl_drake.training.errors import Interrupted, TrainError

    try:
        if args.command == "train":
            _train(args)
        elif args.command == "sweep":
            _sweep(args)
        elif args.command == "analyze":
            from ferl_drake.gait.report import analyze

            s = analyze(args.policy, args.out, seconds=args.seconds, run=args.run,
                        push=not args.no_push, limit_cycle=not args.no_limit_cycle)
            if "robot" in s:  # another robot's policy (gait/robot_dynamics.py)
                print(f"{s['robot']} {s['case']}: gait {s['gait']}; dynamics: {s['verdict']}; "
                      f"wrote {args.out}/analysis.json and gait_diagram.png")
                return 0
            g, lc = s["gait"], s["limit_cycle"]
            cycle = (f"max |λ| = {lc['max_multiplier']:.2f}" if lc["found"] else lc["reason"])
            print(f"gait: {g['gait']} ({g['reason']}); speed {g['speed']:.2f} m/s; limit "
                  f"cycle: {cycle}; wrote {args.out}/report.html")
        elif args.command == "migrate":

            from ferl_drake.control.policy import PolicyFile

            # Every file read and validated before any is rewritten: one bad file, none touched.
            loaded = [(path, PolicyFile.load(path)) for path in args.files]
            for path, pf in loaded:
                try:
                    pf.save(path)  # load reads v1 safely; save writes v2 atomically
                except RuntimeError as e:  # torch.save's failed write (e.g. the disk is full)
                    raise OSError(f"{path}: writing failed ({str(e).splitlines()[0]}); the "
                                  f"file is unchanged") from None
                print(f"{path}: ferl_drake.policy.v2")
        elif args.command == "export" and args.format == "pt2":
            from pathlib import Path

            from ferl_drake.control.policy import PolicyFile
            from ferl_drake.training.export import export_checkpoint, export_program

            src = Path(args.checkpoint)
            pf = export_checkpoint(src, args.out + ".policy.tmp") if src.is_dir() else \
                PolicyFile.load(src)
            Path(args.out + ".policy.tmp").unlink(missing_ok=True)
            export_program(pf, args.out)
            print(f"wrote {args.out} (torch.export, {pf.act_dim} actions, case "
                  f"{pf.default_case})")
        elif args.command == "export":
            from ferl_drake.training.export import export_checkpoint

            pf = export_checkpoint(args.checkpoint, args.out)
            print(f"wrote {args.out} ({pf.act_dim} actions, {pf.hidden} hidden, "
                  f"{pf.meta.get('timesteps', '?')} steps)")
    except Interrupted as e:
        print(f"ferl {args.command}: interrupted: {e}", file=sys.stderr)
        return 130
    except KeyboardInterrupt:
        print(f"ferl {args.command}: interrupted", file=sys.stderr)
        return 130
    except (TrainError, ValueError, OSError) as e:
        print(f"ferl {args.command}: {e}", file=sys.stderr)
        return 2
    except SystemExit as e:  # a usage problem found after parsing: one line, rc 2
        if isinstance(e.code, str):
            print(e.code, file=sys.stderr)
            return 2
        raise
    return 0


if __name__ == "__main__":
    sys.exit(main())
