"""The one frozen Setting: everything a policy was trained in, in one value that travels with it.

A Setting is the case, the versioned robot model, the feedforward's parameters, the action
scale, the plant options (PD gains, plant step, contact model, the unit quaternion), the
control period and the domain options. The training config builds one (``TrainConfig.setting``),
every policy file stores it whole (``PolicyFile.setting``), and ``build_diagram``,
``gymnasium.make`` and the evaluation take one: ``setting=`` rebuilds exactly the training
setting, and a field is changed only by saying so (``setting.replace(plant=...)``).

Each field's default is written once, where the field's type lives (``FeedforwardParams``,
``ActionScale.for_case``, ``PlantOptions``, ``CONTROL_PERIOD``, ``DomainOptions``,
``resources.CURRENT_MODEL``).
"""

from __future__ import annotations

import dataclasses
import math

from ferl_drake.control.feedforward import CONTROL_PERIOD, FeedforwardParams
from ferl_drake.diagram import ActionScale, get_case
from ferl_drake.domain import DomainOptions, Push
from ferl_drake.model import PlantOptions
from ferl_drake.resources import CURRENT_MODEL, model_file, resolve_model

SETTING_FORMAT = "ferl_drake.setting.v1"


class SettingError(ValueError):
    """A setting's field is unknown, of the wrong type or out of range (the message names it)."""


@dataclasses.dataclass(frozen=True)
class Setting:
    case: str = "ferl_varied"
    model: str = CURRENT_MODEL  # a versioned robot model name (resources.model_file)
    feedforward: FeedforwardParams = FeedforwardParams()
    action_scale: ActionScale | None = None  # None: the case's (ActionScale.for_case)
    plant: PlantOptions = PlantOptions()
    control_period: float = CONTROL_PERIOD
    domain: DomainOptions = DomainOptions()

    def __post_init__(self):
        try:
            get_case(self.case)
        except ValueError as e:
            raise SettingError(f"setting.case: {e}") from None
        try:
            versioned = resolve_model(self.model)
            model_file(versioned)
        except (ValueError, FileNotFoundError) as e:
            raise SettingError(f"setting.model: {e}") from None
        object.__setattr__(self, "model", versioned)  # an alias names its version here
        if self.action_scale is None:
            object.__setattr__(self, "action_scale", ActionScale.for_case(self.case))
        for name, typ in (("feedforward", FeedforwardParams), ("action_scale", ActionScale),
                          ("plant", PlantOptions), ("domain", DomainOptions)):
            if not isinstance(getattr(self, name), typ):
                raise SettingError(f"setting.{name} must be a {typ.__name__}, got "
                                   f"{type(getattr(self, name)).__name__}")
        p = self.control_period
        if isinstance(p, bool) or not isinstance(p, (int, float)) or not (
                math.isfinite(p) and 0 < p <= 1):
            raise SettingError(f"setting.control_period must be in (0, 1] s, got {p!r}")
        ratio = p / self.plant.time_step
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise SettingError(f"setting.control_period {p} must be a whole multiple of the "
                               f"plant step {self.plant.time_step}")

    def replace(self, **changes) -> "Setting":
        """A copy with whole fields replaced (explicit overrides: a sim-to-sim plant, …)."""
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise SettingError(f"unknown setting fields {sorted(unknown)}")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        d = {"format": SETTING_FORMAT, "case": self.case, "model": self.model,
             "feedforward": dataclasses.asdict(self.feedforward),
             "action_scale": self.action_scale.to_dict(),
             "plant": dataclasses.asdict(self.plant), "control_period": self.control_period,
             "domain": dataclasses.asdict(self.domain)}
        return _lists(d)

    @classmethod
    def from_dict(cls, d: dict) -> "Setting":
        """The inverse of to_dict; every field checked (a SettingError names the first)."""
        if not isinstance(d, dict) or d.get("format") != SETTING_FORMAT:
            raise SettingError(f"a setting is a {SETTING_FORMAT} mapping")
        known = {f.name for f in dataclasses.fields(cls)} | {"format"}
        if set(d) - known:
            raise SettingError(f"unknown setting fields {sorted(set(d) - known)}")

        def part(name, build):
            try:
                return build(d[name]) if name in d else None
            except (TypeError, ValueError) as e:
                raise SettingError(f"setting.{name}: {e}") from None

        kw = {"case": d.get("case", "ferl_varied"), "model": d.get("model", CURRENT_MODEL)}
        ff = part("feedforward", lambda v: FeedforwardParams(**_tuples(_mapping(v))))
        scale = part("action_scale", ActionScale.from_dict)
        plant = part("plant", lambda v: PlantOptions(**_mapping(v)))
        domain = part("domain", _domain)
        for key, value in (("feedforward", ff), ("action_scale", scale), ("plant", plant),
                           ("domain", domain)):
            if value is not None:
                kw[key] = value
        if "control_period" in d:
            kw["control_period"] = d["control_period"]
        return cls(**kw)


def _mapping(v) -> dict:
    if not isinstance(v, dict):
        raise ValueError(f"must be a mapping, got {type(v).__name__}")
    return v


def _tuples(d: dict) -> dict:
    return {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}


def _domain(v) -> DomainOptions:
    v = dict(_mapping(v))
    if isinstance(v.get("push"), dict):
        v["push"] = Push(**_tuples(v["push"]))
    return DomainOptions.coerce(v)


def _lists(value):
    if isinstance(value, dict):
        return {k: _lists(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_lists(v) for v in value]
    return value
