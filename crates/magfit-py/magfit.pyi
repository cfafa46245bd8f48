"""magfit: three-axis magnetometer calibration that knows when its data is not good enough.

numpy in, numpy out, the numbers of the ``magfit`` command line.
"""

import os
from typing import Any, Optional, Sequence, Tuple, Union, overload

import numpy as np
import numpy.typing as npt

__version__: str

ArrayLike = Union[npt.ArrayLike, Sequence[Sequence[float]]]

class MagfitError(ValueError):
    """Any error magfit reports: bad input or data no calibration fits."""

class InputError(MagfitError):
    """Input magfit cannot use: samples that are not an (N, 3) array of finite numbers, or a
    recording the command line would stop at (its message, without ``magfit: error:``)."""

class TooFewSamplesError(MagfitError):
    """Fewer samples than the model needs."""

class DegenerateError(MagfitError):
    """The samples do not describe an ellipsoid: identical, on one plane, or too elongated."""

class CalibrationError(MagfitError):
    """A calibration document that cannot be read."""

class Calibration:
    """``calibrated = matrix · (raw − offset)``, and what was found fitting it."""

    @property
    def offset(self) -> npt.NDArray[np.float64]: ...
    @property
    def matrix(self) -> npt.NDArray[np.float64]: ...
    @property
    def field(self) -> float: ...
    @property
    def residual_rms(self) -> Optional[float]: ...
    @property
    def model(self) -> Optional[str]: ...
    @property
    def refined(self) -> Optional[bool]: ...
    @property
    def warnings(self) -> list[str]: ...
    @property
    def samples(self) -> Optional[int]: ...
    @property
    def verdict(self) -> Optional[str]: ...
    @property
    def predicted_error(self) -> Optional[float]: ...
    @property
    def gyro(self) -> Optional[dict[str, Any]]: ...
    def apply(self, samples: ArrayLike) -> npt.NDArray[np.float64]: ...
    def to_json(self) -> str: ...
    def to_dict(self) -> dict[str, Any]: ...
    @staticmethod
    def from_json(text: str) -> "Calibration": ...

class Judgement:
    """Every field of ``magfit judge --format json`` as an attribute."""

    start: int
    end: int
    samples: int
    x_empty_bins: int
    x_norm: float
    y_span: float
    y_norm: float
    z_hull_volume: float
    z_norm: float
    fuzzy_error: float
    predicted_error: Optional[float]
    prediction: Optional[dict[str, float]]
    clip_extrapolation: Optional[dict[str, float]]
    coverage: float
    missing_directions: list[dict[str, Any]]
    verdict: str
    reasons: list[str]
    outliers: Optional[dict[str, Any]]
    gyro: Optional[dict[str, Any]]
    @property
    def windows(self) -> list["Judgement"]: ...
    def to_dict(self) -> dict[str, Any]: ...
    def to_json(self) -> str: ...
    @staticmethod
    def from_json(text: str) -> "Judgement": ...

class Magnetometer:
    """One magnetometer of a recording."""

    @property
    def instance(self) -> int: ...
    @property
    def label(self) -> str: ...
    @property
    def device_id(self) -> Optional[int]: ...
    @property
    def columns(self) -> list[str]: ...
    @property
    def column_note(self) -> str: ...
    @property
    def readings(self) -> npt.NDArray[np.float64]: ...

class Recording:
    """What ``magfit.read`` found in a file: every magnetometer and the sensors beside it."""

    @property
    def source(self) -> str: ...
    @property
    def magnetometers(self) -> list[Magnetometer]: ...
    @property
    def readings(self) -> npt.NDArray[np.float64]: ...
    @property
    def time(self) -> Optional[npt.NDArray[np.float64]]: ...
    @property
    def time_column(self) -> Optional[str]: ...
    @property
    def accelerometer(self) -> Optional[npt.NDArray[np.float64]]: ...
    @property
    def accelerometer_columns(self) -> Optional[list[str]]: ...
    @property
    def gyroscope(self) -> Optional[npt.NDArray[np.float64]]: ...
    @property
    def gyroscope_columns(self) -> Optional[list[str]]: ...
    @property
    def attitude(self) -> Optional[npt.NDArray[np.float64]]: ...
    @property
    def position(self) -> Optional[npt.NDArray[np.float64]]: ...
    @property
    def current(self) -> Optional[npt.NDArray[np.float64]]: ...
    @property
    def units(self) -> Optional[str]: ...
    @property
    def notes(self) -> list[str]: ...
    @property
    def header(self) -> list[str]: ...
    def to_dict(self) -> dict[str, Any]: ...

class Report:
    """``magfit fit`` or ``magfit judge`` of a Recording: its text, JSON and calibration(s)."""

    @property
    def command(self) -> str: ...
    @property
    def path(self) -> str: ...
    @property
    def source(self) -> str: ...
    @property
    def verdict(self) -> Optional[str]: ...
    @property
    def instance(self) -> Optional[int]: ...
    @property
    def device_id(self) -> Optional[int]: ...
    @property
    def predicted_error(self) -> Optional[float]: ...
    @property
    def predicted_heading_error_deg(self) -> Optional[float]: ...
    @property
    def calibration(self) -> Optional[Calibration]: ...
    @property
    def calibrations(self) -> list[Calibration]: ...
    @property
    def judgement(self) -> Optional[Judgement]: ...
    @property
    def magnetometers(self) -> list["Report"]: ...
    @property
    def notes(self) -> list[str]: ...
    def text(self) -> str: ...
    def to_json(self) -> str: ...
    def to_dict(self) -> dict[str, Any]: ...

def read(
    path_or_bytes: Union[str, "os.PathLike[str]", bytes, bytearray, memoryview],
    name: Optional[str] = None,
    columns: Union[str, Sequence[Union[str, int]], None] = None,
    skip_bad_lines: bool = False,
) -> Recording: ...

# The options of `magfit fit` / `magfit judge`, under their flags' names in snake_case.
Option = Union[str, int, float, bool, Sequence[str], "os.PathLike[str]", None]

@overload
def fit(recording: Recording, **options: Option) -> Report: ...
@overload
def fit(
    samples: ArrayLike,
    model: str = "ellipsoid",
    refine: bool = True,
    field: Optional[float] = None,
    robust: bool = True,
    max_error: float = 0.01,
    times: Optional[ArrayLike] = None,
    gyro: Optional[ArrayLike] = None,
    gyro_units: str = "rad/s",
) -> Calibration: ...
@overload
def judge(recording: Recording, **options: Option) -> Report: ...
@overload
def judge(
    samples: ArrayLike,
    window: Optional[int] = None,
    field: Optional[float] = None,
    max_error: float = 0.01,
    robust: bool = True,
    times: Optional[ArrayLike] = None,
    gyro: Optional[ArrayLike] = None,
    gyro_units: str = "rad/s",
) -> Judgement: ...
def simulate(
    samples: int = 1000,
    coverage: str = "walk",
    field: float = 50.0,
    noise: float = 0.5,
    inclination: float = 60.0,
    seed: int = 1,
    random_distortion: bool = True,
    correlation: float = 0.0,
    wander: float = 0.0,
    wander_time: float = 200.0,
    misfit: float = 0.0,
    quantum: float = 0.0,
) -> Tuple[npt.NDArray[np.float64], dict[str, Any]]: ...
def vector_error(calibration: Calibration, truth: Union[Calibration, dict[str, Any]]) -> float: ...
