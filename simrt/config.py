"""TOML configuration: reading, validation against pydantic models, the errors they give.

Every error names the file, the key and the rule it broke (``ConfigError``). Lengths in
config files carry their unit in the key (``_mm``, ``_rad``); objects built from them are SI.
Relative paths are resolved against the config file's folder.
"""

from __future__ import annotations

import tomllib
from fractions import Fraction
from pathlib import Path

from pydantic import BaseModel, ConfigDict, ValidationError

ROOT = Path(__file__).resolve().parents[1]
# the Manchester benchmark wheelset (S1002 on UIC60 1:40): the commands' default pair
MBENCH = ROOT / "config" / "wheelrail" / "mbench_s1002_uic60.toml"


class ConfigError(ValueError):
    """A config file broke a rule: message is 'file: key: rule'."""


class Strict(BaseModel):
    """A config section: unknown keys are errors, numbers finite (no nan/inf), values frozen
    once validated."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


def parse_ratio(v) -> float:
    """'1/40', '1:40', 0.025 or 0 -> float."""
    if isinstance(v, int | float):
        return float(v)
    s = str(v).strip().replace(":", "/")
    try:
        return float(Fraction(s))
    except (ValueError, ZeroDivisionError):
        raise ValueError(f"expected a ratio like '1/40' or a number, got {v!r}") from None


def _format_errors(path, err: ValidationError) -> str:
    lines = []
    for e in err.errors():
        key = ".".join(str(x) for x in e["loc"]) or "<root>"
        lines.append(f"{path}: {key}: {e['msg']}")
    return "\n".join(lines)


def read_toml(path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: file not found")
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: not valid TOML: {e}") from None


def validate(model, path, data: dict):
    """Validate a dict against a pydantic model; errors become ConfigError."""
    try:
        return model.model_validate(data)
    except ValidationError as e:
        raise ConfigError(_format_errors(path, e)) from None


def resolve(path, rel: str) -> Path:
    """A path from a config file: relative to the config's folder, else to the repo root."""
    p = Path(rel)
    if p.is_absolute():
        return p
    here = Path(path).parent / p
    return here if here.exists() else ROOT / p
