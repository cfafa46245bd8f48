"""magfit.read, and magfit.fit / magfit.judge of a Recording: the command line's answer.

For every bundled real file, `magfit.fit(magfit.read(F), **o).to_json()` is the JSON
`magfit fit F --format json` (json-lines for several magnetometers) prints with the same
flags, and where the command line stops with an error the exception carries its
message. Run with MAGFIT_BIN the command line built from the same sources:

    MAGFIT_BIN=target/release/magfit pytest crates/magfit-py/tests
"""

import json
import os
import pathlib
import pickle
import shutil
import subprocess
import sys
from typing import Any, Optional

import numpy as np
import pytest

import magfit

ROOT = pathlib.Path(__file__).resolve().parents[3]
REAL = ROOT / "tests" / "data" / "real"
MAGFIT = os.environ.get("MAGFIT_BIN") or shutil.which("magfit") or str(ROOT / "target" / "release" / "magfit")

# The text shapes: every bundled table.
TEXT = sorted(str(p.relative_to(REAL)) for p in REAL.glob("*/*")
              if p.suffix in (".csv", ".txt") and not p.name.startswith(("PROVENANCE", "LICENSE")))
ULOGS = ["px4_pyulog/sample_log_small.ulg", "px4_pyulog/sample_px4_events.ulg",
         "px4_flight_review_ekf_failure/ekf_failure.ulg"]
DATAFLASH = "ardusub_small/small.BIN"
ROSBAG = "ros_inorbit_fake_sensors/fake_sensors_sample.bag"
BROAD = "broad_02_orientation/trial.csv"

# (file under tests/data/real, options): each a case of the CLI against Python.
CASES: list = [(f, {}) for f in TEXT]
CASES += [(f, {}) for f in ULOGS]
CASES += [(f, {"attitude": True, "units": "gauss"}) for f in ULOGS]
CASES += [
    (DATAFLASH, {}),
    (DATAFLASH, {"attitude": True, "units": "mG"}),
    (DATAFLASH, {"attitude": True, "units": "mG", "lat": 47.6, "lon": -122.3, "date": "2020-01-01"}),
    ("px4_flight_review_ekf_failure/ekf_failure.ulg", {"attitude": True, "units": "gauss", "instance": 1}),
    (DATAFLASH, {"instance": 1}),
    (ROSBAG, {}),
    (BROAD, {"orientation": "quat_w,quat_x,quat_y,quat_z"}),
    (BROAD, {"orientation": "quat_w,quat_x,quat_y,quat_z", "position": "pos_x_m,pos_y_m,pos_z_m",
             "rows_where": "movement"}),
    ("hamagure_set1/data-set_1.csv", {"model": "auto", "max_error": 0.02, "keep_outliers": True}),
    ("hamagure_set1/data-set_1.csv", {"units": "uT", "lat": 35.7, "lon": 139.7, "date": "2020-06-01"}),
    ("ck_explorer_accmag/acc_mag_log.csv", {"sensor": "accel"}),
    ("ck_explorer_accmag/acc_mag_log.csv", {"vehicle": True}),
    ("px4_pyulog/sample_log_small.ulg", {"instance": 1, "units": "gauss"}),
    ("px4_pyulog/sample_log_small.ulg", {"instance": 7}),
]


def flags(options: dict) -> list:
    """The command line's flags for keyword options."""
    out = []
    for k, v in options.items():
        flag = "--" + k.replace("_", "-")
        if v is True:
            out.append(flag)
        elif v is not False and v is not None:
            out += [flag, str(v)]
    return out


def cli(command: str, path: str, options: dict, fmt: str) -> subprocess.CompletedProcess:
    return subprocess.run([MAGFIT, command, path, "--format", fmt, *flags(options)],
                          capture_output=True, text=True)


def cli_error(out: subprocess.CompletedProcess) -> Optional[str]:
    """The one-line message the command line stopped with, if it did."""
    errors = [line for line in out.stderr.splitlines() if line.startswith("magfit: error: ")]
    return errors[-1][len("magfit: error: "):] if errors else None


def documents(text: str) -> Any:
    """A JSON document, or the documents of JSON lines."""
    text = text.strip()
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return [json.loads(line) for line in text.splitlines()]


def compare(command: str, path: str, options: dict, recording: Any = None) -> Any:
    """Python's answer against the command line's: the same JSON, or the same error."""
    analysis = magfit.fit if command == "fit" else magfit.judge
    out = cli(command, path, options, "json")
    if cli_error(out) and "magnetometers in this file" in (cli_error(out) or ""):
        out = cli(command, path, options, "json-lines")
    error = cli_error(out)
    if error is not None:
        with pytest.raises(magfit.InputError) as e:
            analysis(recording if recording is not None else magfit.read(path), **options)
        assert str(e.value) == error
        return None
    report = analysis(recording if recording is not None else magfit.read(path), **options)
    assert documents(report.to_json()) == documents(out.stdout)
    return report


@pytest.mark.parametrize("name,options", CASES, ids=[f"{f} {o}" for f, o in CASES])
def test_fit_is_the_command_lines(name: str, options: dict) -> None:
    path = str(REAL / name)
    report = compare("fit", path, options)
    if report is None:
        return
    text = subprocess.run([MAGFIT, "fit", path, *flags(options)], capture_output=True, text=True)
    assert report.text() == text.stdout
    assert report.path in ("sphere", "vehicle", "attitude", "oriented", "several")
    if report.path == "several":
        assert len(report.magnetometers) >= 2
        assert len(report.calibrations) == len(report.magnetometers)
        assert report.calibration is None
    else:
        cal = report.calibration
        assert cal is not None
        doc = report.to_dict()
        assert np.allclose(cal.offset, doc["offset"]) and np.allclose(cal.matrix, doc["matrix"])
        if report.path == "sphere":
            assert cal.verdict == report.verdict == doc["verdict"]


def answer(recording: magfit.Recording, **options: Any) -> str:
    """The JSON of `fit`, or its error."""
    try:
        return magfit.fit(recording, **options).to_json()
    except magfit.InputError as e:
        return f"error: {e}"


@pytest.mark.parametrize("name", [*ULOGS, DATAFLASH, ROSBAG, "hamagure_set1/data-set_1.csv", BROAD])
def test_bytes_give_the_same_answer(name: str) -> None:
    path = str(REAL / name)
    options = {"orientation": "quat_w,quat_x,quat_y,quat_z"} if name == BROAD else {}
    from_bytes = magfit.read(pathlib.Path(path).read_bytes(), name=path)
    from_path = magfit.read(path)
    assert from_bytes.source == from_path.source == path
    assert from_bytes.to_dict() == from_path.to_dict()
    assert answer(from_bytes, **options) == answer(from_path, **options)
    compare("fit", path, options, recording=from_bytes)
    memory = magfit.read(memoryview(bytearray(pathlib.Path(path).read_bytes())), name=path)
    assert answer(memory, **options) == answer(from_path, **options)


JUDGE_CASES = [
    ("hamagure_set1/data-set_1.csv", {"window": 1000}),
    ("qmc5883l_tomisuarez/noisy_raw_data.csv", {}),
    ("qmc5883l_tomisuarez/noisy_raw_data.csv", {"no_noise_correction": True}),
    ("ck_explorer_accmag/acc_mag_log.csv", {"vehicle": True}),
    ("px4_pyulog/sample_log_small.ulg", {}),
    (DATAFLASH, {"units": "mG"}),
]


@pytest.mark.parametrize("name,options", JUDGE_CASES, ids=[f"{f} {o}" for f, o in JUDGE_CASES])
def test_judge_is_the_command_lines(name: str, options: dict) -> None:
    report = compare("judge", str(REAL / name), options)
    if report is not None and report.path == "sphere":
        j = report.judgement
        assert j is not None and j.verdict == report.verdict


def test_simulated_level_drive(tmp_path: pathlib.Path) -> None:
    drive = tmp_path / "drive.csv"
    out = subprocess.run([MAGFIT, "simulate", "--drive", "3", "--seed", "4", "-n", "3000"],
                         capture_output=True, text=True, check=True)
    drive.write_text(out.stdout)
    report = compare("fit", str(drive), {})
    assert report is not None and report.path == "vehicle"
    compare("fit", str(drive), {"vehicle": True, "units": "uT"})
    compare("judge", str(drive), {})


def test_a_clipped_axis_is_named(tmp_path: pathlib.Path) -> None:
    # The real QMC5883L set with y clipped at its 90th percentile: the finding, its limit
    # and the readings left out beside it, as the command line has them.
    rows = np.loadtxt(REAL / "qmc5883l_tomisuarez/noisy_raw_data.csv", delimiter=",", skiprows=3)
    limit = float(np.sort(rows[:, 1])[(len(rows) - 1) * 90 // 100])
    rows[:, 1] = np.minimum(rows[:, 1], limit)
    path = tmp_path / "clipped.csv"
    np.savetxt(path, rows, delimiter=",", header="x,y,z", comments="", fmt="%.17g")
    report = compare("fit", str(path), {})
    assert report is not None
    kinds = report.to_dict()["outliers"]["kinds"]
    clip = next(k for k in kinds if k["kind"] == "saturated")
    pinned = int((rows[:, 1] == limit).sum())
    assert clip["axis"] == "y" and clip["limits"] == [limit]
    assert clip["count"] - clip["beside"] == pinned and clip["beside"] > 0
    assert any(r.startswith(f"y saturates at +{limit:g} in {pinned} samples") for r in report.to_dict()["reasons"])
    # What the clip leaves to extrapolation, in the prediction (the same as the command line's).
    extrapolation = report.to_dict()["clip_extrapolation"]
    assert extrapolation["axis"] == 1 and 0.0 < extrapolation["beyond"] < 0.5
    assert report.to_dict()["predicted_error"] >= extrapolation["error"]
    judged = magfit.judge(magfit.read(str(path)).readings)
    assert judged.clip_extrapolation == extrapolation


@pytest.mark.parametrize("name", [DATAFLASH, "px4_flight_review_ekf_failure/ekf_failure.ulg"])
def test_two_compasses(name: str) -> None:
    path = str(REAL / name)
    recording = magfit.read(path)
    assert len(recording.magnetometers) == 2
    assert all(m.device_id is not None for m in recording.magnetometers)
    report = compare("fit", path, {})
    assert report is not None and report.path == "several"
    parts = report.magnetometers
    assert [p.instance for p in parts] == [m.instance for m in recording.magnetometers]
    assert [p.device_id for p in parts] == [m.device_id for m in recording.magnetometers]
    assert report.to_dict()["magnetometers"] == [p.to_dict() for p in parts]
    assert report.to_dict()["magnetometers"] == documents(report.to_json())
    assert [c.offset.tolist() for c in report.calibrations] == [p.to_dict()["offset"] for p in parts]
    assert any(n.startswith(f"note: {path}: read as") for n in report.notes)


def test_recording_holds_the_sensors() -> None:
    r = magfit.read(str(REAL / "px4_flight_review_ekf_failure/ekf_failure.ulg"))
    n = len(r.readings)
    assert r.readings.shape == (n, 3) and n > 50
    assert r.time is not None and r.time.shape == (n,) and np.all(np.diff(r.time) > 0)
    assert r.time_column == "time_s" and r.units == "gauss"
    assert r.attitude is not None and r.attitude.shape == (n, 4)
    assert r.position is not None and r.position.shape == (n, 3)
    assert r.current is not None and r.current.shape == (n,)
    assert r.notes and r.notes[0].startswith("read as a PX4 ULog")
    assert [m.instance for m in r.magnetometers] == [0, 1]
    assert np.array_equal(r.magnetometers[0].readings, r.readings)
    assert r.magnetometers[0].columns == r.to_dict()["magnetometers"][0]["columns"]
    broad = magfit.read(str(REAL / BROAD))
    assert broad.magnetometers[0].columns == ["mag_x_uT", "mag_y_uT", "mag_z_uT"]
    assert broad.magnetometers[0].column_note == "chosen by their names"
    assert broad.time_column == "t_s"
    assert broad.accelerometer is not None and broad.accelerometer.shape == (len(broad.readings), 3)
    assert broad.gyroscope_columns == ["gyr_x", "gyr_y", "gyr_z"]


def test_garbage_is_the_command_lines_error(tmp_path: pathlib.Path) -> None:
    (tmp_path / "x.ulg").write_bytes(b"garbage")
    out = subprocess.run([MAGFIT, "fit", "x.ulg"], capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode != 0
    with pytest.raises(magfit.InputError) as e:
        magfit.read(b"garbage", name="x.ulg")
    assert str(e.value) == cli_error(out)
    with pytest.raises(magfit.InputError):
        magfit.read(str(tmp_path / "no such file.csv"))
    # Every prefix of a real log is an answer or an error, never a crash.
    log = (REAL / DATAFLASH).read_bytes()
    for n in (0, 1, 3, 17, 200, 4096, 50_000):
        try:
            magfit.fit(magfit.read(log[:n], name="cut.bin"))
        except magfit.MagfitError:
            pass


def test_options_are_checked() -> None:
    r = magfit.read(str(REAL / "hamagure_set1/data-set_1.csv"))
    with pytest.raises(TypeError, match='unknown option "unit"'):
        magfit.fit(r, unit="uT")
    with pytest.raises(TypeError, match="window"):
        magfit.fit(r, window=100)
    with pytest.raises(TypeError, match="attitude"):
        magfit.judge(r, attitude=True)
    with pytest.raises(magfit.MagfitError, match="units"):
        magfit.fit(r, units="furlongs")
    with pytest.raises(magfit.MagfitError, match="max_error"):
        magfit.fit(r, max_error=2)
    with pytest.raises(magfit.MagfitError, match="lat needs lon"):
        magfit.fit(r, lat=45.0)
    with pytest.raises(TypeError):
        magfit.fit(r, "ellipsoid")
    # None is the option's default; a list is the command line's "A,B,C".
    assert magfit.fit(r, units=None).to_json() == magfit.fit(r).to_json()
    cols = r.magnetometers[0].columns
    assert magfit.fit(r, columns=cols).to_json() == magfit.fit(r, columns=",".join(cols)).to_json()


def test_pickles() -> None:
    r = magfit.read(str(REAL / DATAFLASH))
    again = pickle.loads(pickle.dumps(r))
    assert again.to_dict() == r.to_dict()
    assert again.source == r.source
    for report in (magfit.fit(r), magfit.judge(r), magfit.fit(r, attitude=True, units="mG", lat=47.6, lon=-122.3, date="2020-01-01")):
        back = pickle.loads(pickle.dumps(report))
        assert back == report
        assert back.to_json() == report.to_json() and back.text() == report.text()
        assert back.verdict == report.verdict and back.notes == report.notes
        assert back.calibrations == report.calibrations
    assert magfit.fit(again).to_json() == magfit.fit(r).to_json()


def test_arrays_still_work() -> None:
    samples, truth = magfit.simulate(samples=500, coverage="full", seed=1)
    cal = magfit.fit(samples, "ellipsoid", True, None, True, 0.01)
    assert isinstance(cal, magfit.Calibration) and cal.verdict == "accept"
    assert isinstance(magfit.judge(samples, window=100), magfit.Judgement)


def test_recording_example_runs() -> None:
    example = ROOT / "crates" / "magfit-py" / "examples" / "recording.py"
    out = subprocess.run([sys.executable, str(example)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "error: x.ulg:" in out.stdout
