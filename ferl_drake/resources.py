"""Where the package's data is: the robot model and the shipped policies, installed or not."""

from __future__ import annotations

import re
from importlib import resources
from pathlib import Path

_CHECKOUT = Path(__file__).resolve().parent.parent / "models"

# Robot models are versioned: each shipped SDF is <name>_v<N>.sdf, written by
# models/generate_ranger_max.py, and never edited in place (a model edit is a new version;
# tests/test_model.py holds each version's hash). "ranger_max" names the current version.
CURRENT_MODEL = "ranger_max_v2"
MODEL_ALIASES = {"ranger_max": CURRENT_MODEL}


def resolve_model(name: str) -> str:
    """The versioned model an alias names (``"ranger_max"`` → ``"ranger_max_v2"``)."""
    return MODEL_ALIASES.get(name, name)


def data_dir() -> Path:
    """models/ of a checkout, or the installed ``ferl_drake.data`` package (the same files)."""
    if (_CHECKOUT / f"{CURRENT_MODEL}.sdf").is_file():
        return _CHECKOUT
    try:
        return Path(str(resources.files("ferl_drake.data")))
    except ModuleNotFoundError:
        return _CHECKOUT  # neither: the caller's file check names the missing path


_CONFIGS = Path(__file__).resolve().parent.parent / "configs"


def checkout_script(relpath: str):
    """A script of the checkout (``"analysis/fall_blocks.py"``,
    ``"models/generate_ranger_max.py"``, ``"examples/bring_your_own_robot.py"``) loaded as a
    module, registered in sys.modules under its stem (dataclasses and worker processes look
    modules up there): they are scripts, not a package. Only the checkout's own files: the
    path is relative to its root."""
    import importlib.util
    import sys

    path = _CONFIGS.parent / relpath
    if Path(relpath).is_absolute() or ".." in Path(relpath).parts or not path.is_file():
        raise FileNotFoundError(f"no checkout script {relpath!r} (a path under its root)")
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[path.stem] = module
    spec.loader.exec_module(module)
    return module


def configs_dir() -> Path:
    """configs/ of a checkout, or the installed ``ferl_drake.configs`` package (the same files):
    the shipped training config of each case, ``<case>.yaml``."""
    if (_CONFIGS / "ferl_varied.yaml").is_file():
        return _CONFIGS
    try:
        return Path(str(resources.files("ferl_drake.configs")))
    except ModuleNotFoundError:
        return _CONFIGS


def case_config(case: str) -> Path:
    """The shipped training config of a case (what ``ferl train --case`` trains)."""
    from ferl_drake.diagram import get_case

    path = configs_dir() / f"{get_case(case).name}.yaml"
    if not path.is_file():
        raise FileNotFoundError(f"the shipped config of case {case!r} is missing: {path}")
    return path


MODEL_NAME = re.compile(r"[A-Za-z0-9_]+")


def model_file(name: str) -> Path:
    """A shipped robot model by name: ``model_file("ranger_max_v2")``, ``"ranger_max"`` (the
    current version's alias) or ``"ranger_max_v1"`` (the stiff-soled model the first policies
    were trained on)."""
    if not (isinstance(name, str) and MODEL_NAME.fullmatch(name)):
        raise ValueError(f"a robot model name is letters, digits and _, got {name!r}")
    path = data_dir() / f"{resolve_model(name)}.sdf"
    if not path.is_file():
        known = sorted(p.stem for p in data_dir().glob("*.sdf"))
        raise FileNotFoundError(f"no shipped robot model {name!r}; shipped: {known}")
    return path


def robot_spec_path(name: str) -> Path:
    """A shipped robot spec's file by name (models/robots/<name>.yaml), e.g. ``"quadruped"``."""
    from ferl_drake.robot import SpecError

    if not (isinstance(name, str) and MODEL_NAME.fullmatch(name)):
        raise SpecError(f"a robot spec name is letters, digits and _, got {name!r}")
    path = data_dir() / "robots" / f"{name}.yaml"
    if not path.is_file():
        known = sorted(p.stem for p in (data_dir() / "robots").glob("*.yaml"))
        raise SpecError(f"no shipped robot spec {name!r}; shipped: {known}")
    return path


def robot_spec(name: str):
    """A shipped robot spec by name (models/robots/<name>.yaml), e.g. ``"quadruped"``."""
    from ferl_drake.robot import load_spec

    return load_spec(robot_spec_path(name))


def find_robot_spec(ref):
    """The spec a user names: a shipped spec's name (no file suffix, e.g. ``"quadruped"``)
    or the path of a spec's YAML file; the one rule of ``env.robot`` and RobotEnv's `spec`."""
    from ferl_drake.robot import load_spec

    path = Path(ref)
    return load_spec(path) if path.suffix else robot_spec(str(ref))


def shipped_policy(name: str) -> Path:
    """A policy file by its manifest name, e.g. ``shipped_policy("ferl_varied_v2_ds0_s2_8M")``:
    the checkout's or package's copy, else the cache or a download (ferl_drake.manifest.fetch),
    hash-checked. FileNotFoundError names what is missing."""
    from ferl_drake.manifest import ManifestError, fetch

    try:
        return fetch(name[:-3] if name.endswith(".pt") else name)
    except ManifestError as e:
        raise FileNotFoundError(str(e)) from None


def _manifest_groups() -> tuple[dict, dict]:
    """The manifest's settings and judged tables (as ferl_drake.manifest.load_groups reads and
    checks them; read here directly, manifest imports this module); empty when the manifest
    is missing or broken (loading a policy by name then names the problem)."""
    import json

    try:
        data = json.loads((data_dir() / "policies" / "index.json").read_text())
        settings, judged = data.get("settings", {}), data.get("judged", {})
    except (OSError, ValueError, AttributeError):
        return {}, {}
    if not (isinstance(settings, dict) and isinstance(judged, dict)):
        return {}, {}
    return settings, judged


# Their one home is the policy manifest (models/policies/index.json): the settings a shipped
# policy's name may carry after its model (each the config changes its runs were trained with
# beyond the shipped config of its case), and the group each case is judged on now (the
# analysis scripts' default policies and figures draw from it).
POLICY_SETTINGS, SHIPPED_GROUPS = _manifest_groups()
# The shipped robot specs (models/robots/<name>.yaml) beside Ranger Max: a policy trained on
# one carries its name first, e.g. quadruped_ferl_varied_s0_8M.
SHIPPED_ROBOTS = tuple(sorted(p.stem for p in (data_dir() / "robots").glob("*.yaml")))
POLICY_NAME = re.compile(
    (r"(?:(" + "|".join(SHIPPED_ROBOTS) + r")_)?" if SHIPPED_ROBOTS else r"()?")
    + r"(rl|ferl_fixed|ferl_varied)(?:_(v\d+))?(?:_(" + "|".join(POLICY_SETTINGS) + r"))?"
    r"(?:_s(\d+))?(?:_(\d+(?:\.\d+)?M))?")


def parse_policy_name(stem: str) -> dict:
    """The shipped naming, ``[<robot>_]<case>[_v<model>][_<setting>][_s<seed>]_<steps>M``:
    e.g. ``ferl_varied_8M`` (Ranger Max model v1, seed 0), ``ferl_varied_s1_2.4M``,
    ``ferl_varied_v2_s0_8M``, ``ferl_varied_v2_ds0_s1_8M`` (a POLICY_SETTINGS setting),
    ``quadruped_rl_s2_8M`` (a SHIPPED_ROBOTS robot, its model v1); a run's files
    (``ferl_varied_v2_s0_curves.csv``) drop the milestone. Returns robot (None: Ranger Max),
    case, model ("v1", "v2", ...), setting (None or a POLICY_SETTINGS key), group (robot, model
    and setting: the policies judged together over seeds, e.g. "v2 ds0", "quadruped v1"),
    seed, milestone ("8M", or None) and steps (float, or None)."""
    m = POLICY_NAME.fullmatch(stem)
    if m is None:
        raise ValueError(f"{stem!r} is not a shipped policy name "
                         "([<robot>_]<case>[_v2][_<setting>][_s<seed>]_<N>M)")
    robot, case, model, setting, seed, milestone = m.groups()
    model = model or "v1"
    return {"robot": robot or None, "case": case, "model": model, "setting": setting,
            "group": " ".join(x for x in (robot, model, setting) if x), "seed": int(seed or 0),
            "milestone": milestone,
            "steps": float(milestone[:-1]) * 1e6 if milestone else None}


def policy_run_name(stem: str) -> str:
    """The run a shipped policy came from: its name less the milestone
    (``ferl_varied_v2_ds0_s1_8M`` → ``ferl_varied_v2_ds0_s1``), the stem its config, curves and
    run record ship under. A name that is not a policy's, or has no milestone, is a ValueError.
    """
    milestone = parse_policy_name(stem)["milestone"]
    if milestone is None:
        raise ValueError(f"{stem!r} names a run, not a policy (no _<N>M milestone)")
    return stem[: -len(milestone) - 1]


def in_shipped_group(stem: str) -> bool:
    """Whether a shipped policy name belongs to its case's current model and setting (Ranger
    Max's: the paper's claims are judged on it)."""
    info = parse_policy_name(stem)
    return info["robot"] is None and SHIPPED_GROUPS.get(info["case"]) == info["group"]
