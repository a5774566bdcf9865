"""Where the package's data is: the robot model and the shipped policies, installed or not."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

_CHECKOUT = Path(__file__).resolve().parent.parent / "models"


def data_dir() -> Path:
    """models/ of a checkout, or the installed ``ferl_drake.data`` package (the same files)."""
    if (_CHECKOUT / "ranger_max.sdf").is_file():
        return _CHECKOUT
    try:
        return Path(str(resources.files("ferl_drake.data")))
    except ModuleNotFoundError:
        return _CHECKOUT  # neither: the caller's file check names the missing path


def shipped_policy(name: str) -> Path:
    """A shipped policy file by name, e.g. ``shipped_policy("ferl_varied_8M")``."""
    path = data_dir() / "policies" / (name if name.endswith(".pt") else f"{name}.pt")
    if not path.is_file():
        known = sorted(p.stem for p in (data_dir() / "policies").glob("*.pt"))
        raise FileNotFoundError(f"no shipped policy {name!r}; shipped: {known}")
    return path
