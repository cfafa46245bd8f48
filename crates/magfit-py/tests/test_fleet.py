"""examples/fleet.py: a folder of logs calibrated on a local Dask cluster of two workers
into one table, and a compass whose calibration moved between a vehicle's logs flagged."""

import csv
import pathlib
import shutil
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[3]
REAL = ROOT / "tests" / "data" / "real"
FLEET = ROOT / "crates" / "magfit-py" / "examples" / "fleet.py"


def test_fleet_table(tmp_path: pathlib.Path) -> None:
    logs = tmp_path / "logs"
    # Vehicle "rover": one log twice (the same calibration) and a copy whose x readings
    # are shifted by 0.2 (a compass whose hard iron moved).
    rover = logs / "rover"
    rover.mkdir(parents=True)
    shutil.copy(REAL / "hamagure_set1/data-set_1.csv", rover / "a.csv")
    shutil.copy(REAL / "hamagure_set1/data-set_1.csv", rover / "b.csv")
    lines = (REAL / "hamagure_set1/data-set_1.csv").read_text().splitlines()
    shifted = [lines[0]]
    for line in lines[1:]:
        cells = line.split(",")
        cells[0] = repr(float(cells[0]) + 0.2)
        shifted.append(",".join(cells))
    (rover / "c.csv").write_text("\n".join(shifted) + "\n")
    # Vehicle "px4": three logs (two compasses in the first and third); a DataFlash log
    # with no vehicle; a file that is not a log.
    px4 = logs / "px4"
    px4.mkdir()
    shutil.copy(REAL / "px4_pyulog/sample_log_small.ulg", px4 / "1.ulg")
    shutil.copy(REAL / "px4_pyulog/sample_px4_events.ulg", px4 / "2.ulg")
    shutil.copy(REAL / "px4_flight_review_ekf_failure/ekf_failure.ulg", px4 / "3.ulg")
    shutil.copy(REAL / "ardusub_small/small.BIN", logs / "sub.BIN")
    (logs / "broken.ulg").write_bytes(b"garbage")

    out = tmp_path / "fleet.csv"
    run = subprocess.run([sys.executable, str(FLEET), str(logs), "-o", str(out)],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    table = list(csv.DictReader(out.open()))
    by = {(r["file"], r["instance"]): r for r in table}

    assert {r["file"] for r in table} == {"rover/a.csv", "rover/b.csv", "rover/c.csv", "px4/1.ulg",
                                          "px4/2.ulg", "px4/3.ulg", "sub.BIN", "broken.ulg"}
    a, b, c = by[("rover/a.csv", "")], by[("rover/b.csv", "")], by[("rover/c.csv", "")]
    assert a["vehicle"] == "rover" and a["path"] == "sphere" and a["verdict"] in ("accept", "reject")
    assert float(a["predicted_error"]) > 0 and a["moved"] == ""
    assert b["moved"] == "False" and float(b["change"]) < 1e-9
    assert c["moved"] == "True"
    assert abs(float(c["offset_x"]) - float(a["offset_x"]) - 0.2) < 0.01
    assert [a[k] for k in ("m11", "m22", "m33")] == [b[k] for k in ("m11", "m22", "m33")]
    # Two compasses in the first PX4 log, each with its device id, and the same compass
    # found again in the vehicle's second log.
    first = [r for r in table if r["file"] == "px4/1.ulg"]
    assert len(first) == 2 and all(r["device_id"] and r["vehicle"] == "px4" for r in first)
    assert sorted(r["instance"] for r in first) == ["0", "1"]
    # Its compasses have six readings each: an error row each, the log's others go on.
    assert all("too few samples" in r["error"] and r["path"] == "" for r in first)
    third = [r for r in table if r["file"] == "px4/3.ulg"]
    assert sorted(r["instance"] for r in third) == ["0", "1"]
    assert all(r["path"] and r["error"] == "" and r["device_id"] and r["m11"] for r in third)
    second = [r for r in table if r["file"] == "px4/2.ulg"]
    assert second and all(r["error"] == "" for r in second)
    sub = [r for r in table if r["file"] == "sub.BIN"]
    assert sub and all(r["vehicle"] == "" and r["moved"] == "" for r in sub)
    broken = by[("broken.ulg", "")]
    assert broken["error"] and broken["path"] == ""
    assert "moved: rover compass" in run.stderr and "rover/c.csv" in run.stderr
