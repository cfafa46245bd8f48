"""magfit from Python: the command line's numbers, its errors, and round trips.

Run by `.ci/run` (and by hand) with the wheel installed and MAGFIT_BIN the command line
built from the same sources:

    pytest crates/magfit-py/tests
"""

import csv
import io
import json
import os
import pathlib
import pickle
import shutil
import subprocess
import tempfile

import numpy as np
import pytest

import magfit

ROOT = pathlib.Path(__file__).resolve().parents[3]
REAL = ROOT / "tests" / "data" / "real"
MAGFIT = os.environ.get("MAGFIT_BIN") or shutil.which("magfit") or str(ROOT / "target" / "release" / "magfit")

# The seven bundled real sets the command line's reference tests use.
SETS = [
    "qmc5883l_tomisuarez/noisy_raw_data.csv",
    "ck_explorer_accmag/acc_mag_log.csv",
    "hamagure_set1/data-set_1.csv",
    "hamagure_set2/data-set_2.csv",
    "caribou_timspi/imu_gnss_data.csv",
    "wagonwheel_example/data.csv",
    "bazhin_mag_out/mag_out.txt",
]


def cli(*args: str, stdin: str = "") -> subprocess.CompletedProcess:
    return subprocess.run([MAGFIT, *args], capture_output=True, text=True, input=stdin)


def samples_of(path: pathlib.Path, columns: list) -> np.ndarray:
    """The samples the command line reads from `path`: `magfit apply` of the identity
    calibration on the columns it chose, printed to full precision."""
    with tempfile.TemporaryDirectory() as d:
        identity = pathlib.Path(d) / "identity.json"
        identity.write_text(json.dumps({
            "offset": [0.0, 0.0, 0.0],
            "matrix": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            "field": 1.0,
            "columns": columns,
        }))
        out = cli("apply", "--calibration", str(identity), str(path))
        assert out.returncode == 0, out.stderr
    rows = list(csv.reader(io.StringIO(out.stdout)))
    # x, y, z, magnitude, then heading columns when the file has an accelerometer.
    m = rows[0].index("magnitude")
    assert rows[0][m - 3:m + 1] == ["x", "y", "z", "magnitude"]
    return np.array([[float(v) for v in r[m - 3:m]] for r in rows[1:]])


def close(a, b, tol: float = 1e-12) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return bool(np.all(np.abs(a - b) <= tol * np.maximum(1.0, np.abs(b))))


def same_missing(python: list, cli_missing: list) -> None:
    assert len(python) == len(cli_missing)
    for p, c in zip(python, cli_missing):
        assert close(p["direction"], c["direction"]) and p["fraction"] == c["fraction"]
        assert p["advice"] == c["advice"]


@pytest.mark.parametrize("name", SETS)
def test_fit_and_judge_equal_the_command_line(name: str) -> None:
    path = REAL / name
    want = json.loads(cli("fit", str(path), "--format", "json").stdout)
    samples = samples_of(path, want["columns"])
    assert samples.shape == (want["samples"] + (want["outliers"] or {}).get("count", 0), 3)
    cal = magfit.fit(samples)
    for key in ("offset", "matrix"):
        assert close(getattr(cal, key), want[key]), key
    assert close(cal.field, want["field"])
    assert close(cal.predicted_error, want["predicted_error"])
    assert cal.verdict == want["verdict"]
    assert cal.model == want["model"] and cal.refined == want["refined"]
    same_missing(cal.to_dict()["missing_directions"], want["missing_directions"])

    judged = json.loads(cli("judge", str(path), "--format", "json", "--window", "200").stdout)
    j = magfit.judge(samples, window=200)
    o = judged["overall"]
    assert close(j.predicted_error, o["predicted_error"])
    for part in ("error", "independent", "consecutive", "directional"):
        assert close(j.prediction[part], o["prediction"][part]), part
    assert j.verdict == o["verdict"] and j.reasons == o["reasons"]
    assert j.coverage == o["coverage"] and j.x_empty_bins == o["x_empty_bins"]
    assert close([j.y_span, j.z_hull_volume, j.fuzzy_error], [o["y_span"], o["z_hull_volume"], o["fuzzy_error"]])
    same_missing(j.missing_directions, o["missing_directions"])
    assert len(j.windows) == len(judged["windows"])
    for w, c in zip(j.windows, judged["windows"]):
        assert (w.start, w.end, w.verdict) == (c["start"], c["end"], c["verdict"])
        if c["predicted_error"] is not None:
            assert close(w.predicted_error, c["predicted_error"])


def test_apply_round_trips_with_the_command_line() -> None:
    path = REAL / "hamagure_set1" / "data-set_1.csv"
    with tempfile.TemporaryDirectory() as d:
        saved = pathlib.Path(d) / "cal.json"
        assert cli("fit", str(path), "-o", str(saved)).returncode == 0
        cal = magfit.Calibration.from_json(saved.read_text())
        out = cli("apply", "--calibration", str(saved), str(path))
    rows = list(csv.reader(io.StringIO(out.stdout)))[1:]
    theirs = np.array([[float(v) for v in r[-4:-1]] for r in rows])
    ours = cal.apply(samples_of(path, ["x", "y", "z"]))
    assert ours.shape == theirs.shape
    assert close(ours, theirs)
    # The document read back is the identity of to_json, and pickles to an equal one.
    assert magfit.Calibration.from_json(cal.to_json()) == cal
    assert pickle.loads(pickle.dumps(cal)) == cal
    assert cal.to_dict()["columns"] == ["x", "y", "z"]


def test_a_fit_from_python_round_trips_and_travels() -> None:
    samples, truth = magfit.simulate(samples=600, coverage="full", seed=3)
    cal = magfit.fit(samples)
    again = magfit.Calibration.from_json(cal.to_json())
    assert again == cal and again.to_json() == cal.to_json()
    assert pickle.loads(pickle.dumps(cal)) == cal
    assert magfit.vector_error(cal, truth) < 0.01
    assert magfit.vector_error(truth["calibration"], truth) < 1e-12
    j = magfit.judge(samples, window=200)
    back = pickle.loads(pickle.dumps(j))
    assert back == j and back.to_dict() == j.to_dict() and len(back.windows) == 3


def test_many_files_at_once_give_the_single_file_results() -> None:
    paths = [str(REAL / s) for s in SETS]
    out = cli("judge", *paths[:3], str(REAL / "no such file.csv"), *paths[3:], "--format", "json-lines")
    assert out.returncode == 2, out.stderr
    lines = [json.loads(line) for line in out.stdout.splitlines()]
    assert len(lines) == 8
    assert lines[3] == {"source": str(REAL / "no such file.csv"), "error": f"{REAL / 'no such file.csv'}: no such file"}
    assert out.stderr.count("magfit: error:") == 1
    singles = [json.loads(cli("judge", p, "--format", "json").stdout) for p in paths]
    assert lines[:3] + lines[4:] == singles


def test_pandas_style_and_lists_are_samples() -> None:
    samples, _ = magfit.simulate(samples=300, coverage="full", seed=4)
    a = magfit.fit(samples)
    # Fortran order, float32 and plain lists are converted; the numbers stay those of the data.
    assert np.allclose(magfit.fit(np.asfortranarray(samples)).offset, a.offset, rtol=0, atol=1e-12)
    assert np.allclose(magfit.fit(samples.tolist()).offset, a.offset, rtol=0, atol=1e-12)
    assert magfit.fit(samples.astype(np.float32)).verdict == "accept"


def plane() -> np.ndarray:
    t = np.linspace(0, 2 * np.pi, 100, endpoint=False)
    return np.column_stack([np.cos(t), np.sin(t), np.zeros_like(t)]) * 50.0


@pytest.mark.parametrize(
    "samples, error, message",
    [
        (np.array([[1.0, 2.0, np.nan]] * 20), magfit.InputError, "sample 1 is NaN or infinite"),
        (np.array([[1.0, np.inf, 2.0]] * 20), magfit.InputError, "sample 1 is NaN or infinite"),
        (np.zeros((20, 2)), magfit.InputError, "samples must be an (N, 3) array, got shape (20, 2)"),
        (np.zeros((5, 3)) + np.arange(5)[:, None], magfit.TooFewSamplesError, "too few samples: the model needs at least 9, got 5"),
        (np.ones((50, 3)), magfit.DegenerateError, "all samples are the same point"),
        (plane(), magfit.DegenerateError, "samples lie on a single plane"),
        ("not numbers", magfit.InputError, "samples"),
    ],
)
def test_bad_input_raises_the_documented_exception(samples, error, message) -> None:
    with pytest.raises(error) as caught:
        magfit.fit(samples)
    assert message in str(caught.value)
    assert isinstance(caught.value, magfit.MagfitError) and isinstance(caught.value, ValueError)


def test_the_command_line_says_the_same() -> None:
    with tempfile.TemporaryDirectory() as d:
        few = pathlib.Path(d) / "few.csv"
        few.write_text("x,y,z\n" + "".join(f"{i},{2 * i},{i * i}\n" for i in range(5)))
        flat = pathlib.Path(d) / "plane.csv"
        flat.write_text("x,y,z\n" + "".join(f"{x},{y},{z}\n" for x, y, z in plane()))
        for path, samples in ((few, np.zeros((5, 3)) + np.array([[i, 2 * i, i * i] for i in range(5)])), (flat, plane())):
            # From a file the command line takes readings on one plane for a vehicle's level
            # turns; from standard input it cannot read them twice and says what fit() says.
            out = cli("fit", "-", stdin=path.read_text())
            assert out.returncode == 2
            with pytest.raises(magfit.MagfitError) as caught:
                magfit.fit(samples)
            assert str(caught.value) in out.stderr


def test_judge_rejects_what_fit_cannot_fit_and_says_why() -> None:
    j = magfit.judge(plane())
    assert j.verdict == "reject" and "single plane" in j.reasons[0]
    assert j.predicted_error is None


def test_the_interpreter_runs_other_threads_while_fitting() -> None:
    import threading
    samples, _ = magfit.simulate(samples=200_000, coverage="walk", seed=5)
    ticks = []
    stop = threading.Event()

    def count() -> None:
        while not stop.is_set():
            ticks.append(1)

    t = threading.Thread(target=count)
    t.start()
    magfit.fit(samples)
    stop.set()
    t.join()
    # With the interpreter held for the whole fit, the other thread would tick only at the
    # switch interval's few chances.
    assert len(ticks) > 1000, len(ticks)


def test_the_docstring_examples_run() -> None:
    import doctest

    runner = doctest.DocTestRunner()
    for f in (magfit.fit, magfit.judge):
        test = doctest.DocTestParser().get_doctest(f.__doc__ or "", {"magfit": magfit}, f.__name__, None, 0)
        assert test.examples, f.__name__
        runner.run(test)
    assert runner.failures == 0


def test_the_gyroscope_gives_the_command_lines_calibration() -> None:
    path = ROOT / "tests" / "data" / "reference" / "broad_21_gyro" / "trial.csv"
    table = np.genfromtxt(path, delimiter=",", names=True)
    mag = np.column_stack([table["mag_x_uT"], table["mag_y_uT"], table["mag_z_uT"]])
    rate = np.column_stack([table["gyr_x"], table["gyr_y"], table["gyr_z"]])
    want = json.loads(
        cli("fit", str(path), "--columns", "mag_x_uT,mag_y_uT,mag_z_uT", "--gyro", "gyr_x,gyr_y,gyr_z",
            "--format", "json").stdout
    )
    cal = magfit.fit(mag, times=table["t_s"], gyro=rate)
    assert close(cal.offset, want["offset"], 1e-9) and close(cal.matrix, want["matrix"], 1e-9)
    assert cal.gyro is not None and cal.gyro["segments"] == want["gyro"]["segments"]
    assert magfit.fit(mag).gyro is None
    j = magfit.judge(mag, times=table["t_s"], gyro=np.degrees(rate), gyro_units="deg/s")
    assert j.verdict == want["verdict"] and j.gyro["samples"] == want["gyro"]["samples"]
    with pytest.raises(magfit.MagfitError, match="needs times"):
        magfit.fit(mag, gyro=rate)
    # Times alone: the rests thinned, as `magfit fit` of the file (it has a time column).
    blind = json.loads(cli("fit", str(path), "--columns", "mag_x_uT,mag_y_uT,mag_z_uT", "--format", "json").stdout)
    timed = magfit.fit(mag, times=table["t_s"])
    assert close(timed.offset, blind["offset"], 1e-9) and close(timed.matrix, blind["matrix"], 1e-9)
    assert timed.to_dict()["rests"]["rests"] == blind["rests"]["rests"] >= 1
    with pytest.raises(magfit.MagfitError, match="one row each"):
        magfit.fit(mag, times=table["t_s"][:-1], gyro=rate)
    bad = table["t_s"].copy()
    bad[-1] = np.inf
    with pytest.raises(magfit.MagfitError, match="not a finite number"):
        magfit.fit(mag, times=bad, gyro=rate)
