"""Seeded fuzzing of what users hand the project: policy-file fields, config YAML, `--set`
values and robot specs. Every mutation either loads or fails with the project's own error
(PolicyFileError, ConfigError, SpecError) in one line — never another exception, never a hang.
"""

import dataclasses
import math
import time

import numpy as np
import pytest
import torch
import yaml
from conftest import random_policy

from ferl_drake.control.policy import PolicyFile, PolicyFileError
from ferl_drake.robot import RANGER_MAX, SpecError, spec_from_dict, spec_to_dict
from ferl_drake.training.config import ConfigError, TrainConfig, from_dict, parse_yaml

rng = np.random.default_rng(2026)
ODD_VALUES = [None, True, -1, 0, 1e9, -1e300, math.nan, math.inf, "x", "", [], [1, "a"],
              {"a": 1}, [[1.0] * 3] * 2, 2**70, b"bytes", -0.0, 1e-320]


def odd():
    """A value of the kind a corrupt or hostile file holds."""
    v = ODD_VALUES[rng.integers(len(ODD_VALUES))]
    return v() if callable(v) else v


def test_policy_files_with_fuzzed_fields_load_or_refuse_in_one_line(tmp_path):
    good = tmp_path / "good.pt"
    random_policy().save(good)
    payload = torch.load(good, weights_only=True)
    keys = [k for k in payload if k != "format"]
    outcomes = {"loaded": 0, "refused": 0}
    for i in range(120):
        bad = dict(payload)
        for key in rng.choice(keys, size=rng.integers(1, 3), replace=False):
            bad[str(key)] = odd()
        path = tmp_path / f"f{i}.pt"
        try:
            torch.save(bad, path)
        except Exception:  # torch cannot even write it (bytes, huge ints): nothing to load
            continue
        t0 = time.perf_counter()
        try:
            PolicyFile.load(path)
            outcomes["loaded"] += 1
        except PolicyFileError as e:
            assert "\n" not in str(e) and len(str(e)) < 600, str(e)
            outcomes["refused"] += 1
        assert time.perf_counter() - t0 < 5
    assert outcomes["refused"] > 100  # almost every mutation is refused, none crashes


def _mutate_config(d: dict) -> dict:
    d = {k: dict(v) if isinstance(v, dict) else v for k, v in d.items()}
    section = rng.choice(list(d))
    if isinstance(d[section], dict) and d[section]:
        key = rng.choice(list(d[section]))
        d[section][key] = odd()
    else:
        d[section] = odd()
    return d


def test_fuzzed_configs_are_config_errors_or_valid_configs():
    base = TrainConfig().to_dict()
    errors = 0
    for _ in range(200):
        d = _mutate_config(base)
        try:
            text = yaml.safe_dump(d)
        except yaml.YAMLError:
            continue
        try:
            from_dict(parse_yaml(text, "fuzzed config"))
        except ConfigError as e:
            assert "\n" not in str(e)
            errors += 1
    assert errors > 120


@pytest.mark.parametrize("seed", range(3))
def test_fuzzed_set_values_are_config_errors(seed):
    """`--set KEY=VALUE` with random text for VALUE: parsed by the strict YAML, then typed."""
    r = np.random.default_rng(seed)
    alphabet = list("[]{}:,&*!|>'\"#-?@% \tab01.e") + ["!!python/object", "&a", "*a", "\n"]
    keys = ["seed", "hyperparameters.learning_rate", "env.joint_scale", "runtime.n_envs",
            "feedforward.theta_up", "randomization.push_window", "env.robot"]
    for _ in range(150):
        text = "".join(r.choice(alphabet, size=r.integers(1, 12)))
        try:
            value = parse_yaml(text, "--set")
            TrainConfig().replace(**{str(r.choice(keys)): value})
        except ConfigError as e:
            assert "\n" not in str(e)


def test_fuzzed_robot_specs_are_spec_errors_or_valid_specs():
    base = spec_to_dict(RANGER_MAX)
    refused = 0
    for _ in range(200):
        d = dict(base)
        key = rng.choice(list(d))
        if key == "states" and rng.uniform() < 0.7:  # inside a state or a target
            states = [dict(s) for s in d["states"]]
            s = states[rng.integers(len(states))]
            field = rng.choice(list(s))
            if field == "targets" and s["targets"]:
                targets = [dict(t) for t in s["targets"]]
                targets[0][str(rng.choice(list(targets[0])))] = odd()
                s["targets"] = targets
            else:
                s[str(field)] = odd()
            d["states"] = states
        else:
            d[str(key)] = odd()
        try:
            spec_from_dict(d)
        except SpecError as e:
            assert "\n" not in str(e) and len(str(e)) < 800
            refused += 1
    assert refused > 150
    assert dataclasses.is_dataclass(spec_from_dict(base))
