#!/usr/bin/env python3
"""Clean data: the noise correction must not cost accuracy where there is little noise.
`magfit simulate --random-distortion` at field 50, σ 0.1 and 0.25 (0.2 and 0.5 % of the
field), six coverages, N 300–30 000, seeds 1–3 (108 fits); each fitted with and without
`--no-noise-correction`; prints, per coverage, the RMS ε of each and their ratio.

    scripts/noise_clean.py MAGFIT
"""
import itertools, json, math, os, subprocess, sys, tempfile
import numpy as np

magfit = sys.argv[1]
coverages = ["full", "walk", "cap:90", "cap:150", "band:60", "circles:3"]
tmp = tempfile.mkdtemp()
csv, truth = os.path.join(tmp, "s.csv"), os.path.join(tmp, "t.json")


# Uniform directions (a Fibonacci lattice) for the full-sphere vector error.
k = np.arange(5000) + 0.5
z = 1 - 2 * k / 5000
u = np.stack([np.sqrt(1 - z * z) * np.cos(np.pi * (1 + 5 ** 0.5) * k),
              np.sqrt(1 - z * z) * np.sin(np.pi * (1 + 5 ** 0.5) * k), z], axis=1)


def epsilon(cal, d):
    """ε of the convention: min over rotations Q and scales s of RMS |c/s − Q·u|, in %."""
    h = d["field"] * u @ np.array(d["w"]).T + np.array(d["offset"])
    c = (h - np.array(cal["offset"])) @ np.array(cal["matrix"]).T
    a, _, bt = np.linalg.svd(c.T @ u)
    q = a @ np.diag([1, 1, np.sign(np.linalg.det(a @ bt))]) @ bt  # c ≈ s Q u
    qu = u @ q.T
    t = np.sum(c * qu) / np.sum(c * c)
    return 100 * math.sqrt(np.mean(np.sum((t * c - qu) ** 2, axis=1)))


def actual(extra):
    r = subprocess.run([magfit, "fit", csv, "--format", "json"] + extra, capture_output=True, text=True)
    try:
        cal = json.loads(r.stdout)
    except ValueError:
        return float("nan")
    return epsilon(cal, json.load(open(truth))["distortion"])


print("| coverage | fits | RMS ε corrected % | RMS ε plain (ML) % | ratio |")
print("|---|---|---|---|---|")
for cov in coverages:
    corrected, plain = [], []
    for n, sigma, seed in itertools.product([300, 3000, 30000], [0.1, 0.25], [1, 2, 3]):
        subprocess.run([magfit, "simulate", "--random-distortion", "--noise", str(sigma), "--seed", str(seed),
                        "--coverage", cov, "-n", str(n), "--truth", truth, "-o", csv], check=True, capture_output=True)
        corrected.append(actual([]))
        plain.append(actual(["--no-noise-correction"]))
    rms = lambda v: math.sqrt(sum(x * x for x in v if x == x) / max(1, sum(1 for x in v if x == x)))
    a, b = rms(corrected), rms(plain)
    print(f"| {cov} | {len(corrected)} | {a:.4f} | {b:.4f} | {a / b:.3f} |", flush=True)
