"""Calibrate a bundled real recording from Python, as README's "From Python" shows.

    python crates/magfit-py/examples/calibrate.py
"""

import pathlib

import numpy as np

import magfit

root = pathlib.Path(__file__).resolve().parents[3]
data = np.loadtxt(root / "tests/data/real/hamagure_set1/data-set_1.csv", delimiter=",", skiprows=1)

cal = magfit.fit(data)
print(cal.verdict, cal.offset, cal.field)
calibrated: np.ndarray = cal.apply(data)
print("|B| after:", float(np.linalg.norm(calibrated, axis=1).std() / cal.field))

judgement = magfit.judge(data, window=1000)
for w in judgement.windows:
    print(w.start, w.end, w.verdict, w.predicted_error)
for m in judgement.missing_directions:
    print(m["advice"])

try:
    magfit.fit(data[:, :2])
except magfit.InputError as e:
    print("error:", e)
