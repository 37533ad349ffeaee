"""Validated scenario models and the named presets.

A scenario is a YAML file (see docs/scenarios.md) loaded into frozen pydantic models.
Angles are given in degrees and rates in Hz here, at the edge, and converted to SI by
the code that builds the world. Any invalid value raises :class:`~specfuse.core.errors.InputError`
with one line naming the field and the value.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from specfuse.core.config import CONFIG_RULES, Fraction, NonNegative, Positive, describe_error
from specfuse.core.errors import InputError
from specfuse.core.params import DeckSensorModel

__all__ = [
    "DeckImuSpec", "GustSpec", "ParametricRaoSpec", "Scenario", "VesselSpec", "WaveSpec", "WindSpec", "load_scenario",
    "parse_scenario", "preset_names",
]  # fmt: skip

PRESET_DIR = Path(__file__).parent / "scenarios"

DampingRatio = Annotated[float, Field(gt=0, lt=1)]
Vector3 = tuple[float, float, float]


class _Model(BaseModel):
    model_config = ConfigDict(**{k: v for k, v in CONFIG_RULES.items() if k != "arbitrary_types_allowed"}, frozen=True)


class WaveSpec(_Model):
    """Sea state: a JONSWAP or Pierson-Moskowitz spectrum and its direction."""

    spectrum: Literal["jonswap", "pierson-moskowitz"] = "jonswap"
    hs_m: Positive
    tp_s: Positive
    gamma: Annotated[float, Field(ge=1, le=10)] = 3.3
    heading_deg: float = 180.0
    spreading_s: Positive | None = None
    n_components: Annotated[int, Field(ge=16, le=20000)] = 800

    @property
    def peak_enhancement(self) -> float:
        """The gamma actually used (1 for Pierson-Moskowitz)."""
        return 1.0 if self.spectrum == "pierson-moskowitz" else self.gamma


class ParametricRaoSpec(_Model):
    """Second-order RAO model for quick studies (see :class:`specfuse.world.rao.ParametricRao`)."""

    length_m: Positive = 5.5
    beam_m: Positive = 2.0
    heave_period_s: Positive = 1.6
    roll_period_s: Positive = 2.6
    pitch_period_s: Positive = 1.7
    heave_damping: DampingRatio = 0.25
    roll_damping: DampingRatio = 0.08
    pitch_damping: DampingRatio = 0.25
    cog_height_m: float = 0.1


class VesselSpec(_Model):
    """The platform: RAO source, course, and where the pad and the deck IMU sit."""

    rao: Literal["bem-usv55", "parametric"] = "bem-usv55"
    parametric: ParametricRaoSpec = ParametricRaoSpec()
    heading_deg: float = 0.0
    speed_mps: NonNegative = 1.0
    pad_offset_m: Vector3 = (-1.2, 0.0, 0.45)
    imu_offset_m: Vector3 = (0.0, 0.0, 0.3)


class GustSpec(_Model):
    """A discrete 1-cosine gust added to the wind."""

    start_s: NonNegative
    duration_s: Positive
    peak_mps: NonNegative
    direction_deg: float | None = None


class WindSpec(_Model):
    """Mean wind, Dryden turbulence and discrete gusts."""

    mean_mps: NonNegative
    direction_deg: float = 180.0
    sigma_mps: NonNegative | tuple[NonNegative, NonNegative, NonNegative] | None = None
    altitude_m: Positive = 10.0
    gusts: tuple[GustSpec, ...] = ()

    @property
    def sigma_uvw(self) -> tuple[float, float, float] | None:
        """Per-axis intensities, or ``None`` for the MIL-F-8785C low-altitude model."""
        if self.sigma_mps is None or isinstance(self.sigma_mps, tuple):
            return self.sigma_mps
        return (self.sigma_mps,) * 3


class DeckImuSpec(_Model):
    """The deck IMU/GNSS the predictor sees: rate, noise, bias, dropouts, outliers."""

    rate_hz: Annotated[float, Field(gt=0, le=1000)] = 50.0
    attitude_noise_deg: NonNegative = 0.05
    gyro_noise_dps: NonNegative = 0.1
    gyro_bias_dps: NonNegative = 0.05
    accel_noise_mps2: NonNegative = 0.02
    accel_bias_mps2: NonNegative = 0.01
    gnss_noise_m: NonNegative = 0.02
    gnss_vertical_noise_m: NonNegative = 0.03
    dropout_prob: Fraction = 0.0
    outlier_prob: Fraction = 0.0
    outlier_sigma: Positive = 10.0

    def sensor_model(self) -> DeckSensorModel:
        """What the flight software is told of this sensor: its rate and white-noise levels, in SI."""
        return DeckSensorModel(
            rate_hz=self.rate_hz,
            attitude_noise_rad=math.radians(self.attitude_noise_deg),
            gyro_noise_radps=math.radians(self.gyro_noise_dps),
            accel_noise_mps2=self.accel_noise_mps2,
            gnss_noise_m=self.gnss_noise_m,
            gnss_vertical_noise_m=self.gnss_vertical_noise_m,
        )


class Scenario(_Model):
    """One simulated world: waves, vessel, wind and the deck sensors."""

    name: str
    description: str = ""
    waves: WaveSpec
    vessel: VesselSpec = VesselSpec()
    wind: WindSpec
    deck_imu: DeckImuSpec = DeckImuSpec()

    def to_yaml(self) -> str:
        """The full scenario (defaults included) as YAML a user can edit and load back."""
        return yaml.safe_dump(self.model_dump(mode="json"), sort_keys=False)


def preset_names() -> list[str]:
    """Names of the shipped presets, sorted naturally."""
    return sorted((p.stem for p in PRESET_DIR.glob("*.yaml")), key=_natural_key)


def load_scenario(name_or_path: str) -> Scenario:
    """Load a preset by name or a scenario YAML file by path.

    Raises
    ------
    InputError
        Unknown preset, unreadable file, bad YAML, or an invalid field (one line).
    """
    path = Path(name_or_path)
    if path.suffix.lower() not in (".yaml", ".yml"):
        if name_or_path not in preset_names():
            raise InputError(
                f"unknown scenario preset {name_or_path!r} (known: {', '.join(preset_names())};"
                " or give a path to a .yaml file)"
            )
        path = PRESET_DIR / f"{name_or_path}.yaml"
    try:
        raw = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise InputError(f"cannot read scenario file {str(path)!r}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise InputError(f"scenario file {str(path)!r} is not valid YAML{where}") from None
    if not isinstance(raw, dict):
        raise InputError(f"scenario file {str(path)!r} must hold a mapping of fields")
    return parse_scenario(raw, source=str(path))


def parse_scenario(raw: dict, source: str = "scenario") -> Scenario:
    """Validate a mapping into a :class:`Scenario`, or raise a one-line InputError."""
    try:
        return Scenario.model_validate(raw)
    except ValidationError as exc:
        raise InputError(f"{source}: {describe_error(exc)}") from None


def _natural_key(name: str) -> tuple:
    head, _, tail = name.rpartition("-")
    return (head, int(tail)) if tail.isdigit() else (name, 0)
