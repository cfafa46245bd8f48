"""Read a flight log and calibrate it as `magfit fit` does, from Python.

    python crates/magfit-py/examples/recording.py
"""

import json
import pathlib

import numpy as np

import magfit

root = pathlib.Path(__file__).resolve().parents[3]
log = root / "tests/data/real/px4_flight_review_ekf_failure/ekf_failure.ulg"

recording = magfit.read(log)  # or magfit.read(data, name="flight.ulg") of bytes
for m in recording.magnetometers:
    print(m.instance, m.device_id, m.columns, m.readings.shape)
time: np.ndarray = recording.time if recording.time is not None else np.arange(len(recording.readings))
print(f"{time[-1] - time[0]:.1f} s;", recording.notes[0])

report = magfit.fit(recording, units="gauss")  # the options of `magfit fit`, in snake_case
print(report.path, report.verdict)
for part in report.magnetometers:
    cal = part.calibration
    assert cal is not None
    print(part.instance, part.device_id, part.verdict, cal.offset.round(4), part.predicted_error)
document = json.loads(report.to_json().splitlines()[0])  # `magfit fit --format json-lines`
print(sorted(document)[:5])

one = magfit.fit(recording, instance=0, attitude=True, units="gauss")
print(one.path, one.verdict, one.predicted_heading_error_deg)
try:
    magfit.read(b"garbage", name="x.ulg")
except magfit.InputError as e:
    print("error:", e)
