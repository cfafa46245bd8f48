#!/usr/bin/env python3
"""magfit's pipeline as a researcher would write it in Python: the peer it is timed against.

numpy least squares for the closed-form fits (the same Li-Griffiths ellipsoid-specific fit,
k = 4), scipy's least_squares (Levenberg-Marquardt) for the geometric refinement,
scipy.spatial.ConvexHull for the paper's Z, numpy for X, Y, the 27-rule TSK inference, the
information-based prediction and the equal-area coverage. Written from the equations in
magfit's README and paper summary, not translated from its Rust.

    magfit_ref.py fit FILE            one JSON object: calibration and judgement
    magfit_ref.py time FILE REPS      in-process seconds per call of each kernel (JSON)
"""

import json
import os
import re
import sys
import time

import numpy as np
import pandas as pd
from scipy.optimize import least_squares
from scipy.spatial import ConvexHull, QhullError


def tuned_constants():
    """The paper's fuzzy system with magfit's tuned constants, read from their one source
    (crates/magfit/src/judge/rules.rs: `magfit tune-fuzzy` rewrites them there)."""
    rules = os.path.join(os.path.dirname(os.path.abspath(__file__)), "../../crates/magfit/src/judge/rules.rs")
    text = open(rules, encoding="utf-8").read()

    def numbers(name):
        body = re.search(r"pub const " + name + r"[^=]*=\s*(\[.*?\]);", text, re.S).group(1)
        return [float(v) for v in re.findall(r"-?\d+\.\d+", body)]

    b = numbers("BREAKPOINTS")
    return [b[0:3], b[3:6], b[6:9]], numbers("OUTPUTS")


BREAKPOINTS, OUTPUTS = tuned_constants()
HULL_SAMPLES = 20_000


def load(path):
    frame = pd.read_csv(path, comment="#")
    cols = [c for c in ("x", "y", "z") if c in frame.columns]
    data = frame[cols] if len(cols) == 3 else frame.iloc[:, :3]
    return data.to_numpy(dtype=float)


# ---------------------------------------------------------------- fits


def normalise(h):
    centre = h.mean(axis=0)
    scale = np.sqrt(((h - centre) ** 2).sum(axis=1).mean())
    return (h - centre) / scale, centre, scale


def design(x):
    X, Y, Z = x[:, 0], x[:, 1], x[:, 2]
    return np.column_stack([X * X, Y * Y, Z * Z, 2 * Y * Z, 2 * X * Z, 2 * X * Y, 2 * X, 2 * Y, 2 * Z, np.ones(len(x))])


def sqrtm_spd(m):
    w, v = np.linalg.eigh((m + m.T) / 2)
    return (v * np.sqrt(w)) @ v.T


def quadric_to_ellipsoid(v):
    a, b, c, f, g, hh, p, q, r, d = v
    Q = np.array([[a, hh, g], [hh, b, f], [g, f, c]])
    centre = -np.linalg.solve(Q, np.array([p, q, r]))
    k = centre @ Q @ centre - d
    return centre, sqrtm_spd(Q / k)


def sphere_closed(x):
    # |x|^2 + 2 p.x + d = 0 by linear least squares.
    A = np.column_stack([2 * x, np.ones(len(x))])
    rhs = -(x * x).sum(axis=1)
    sol, *_ = np.linalg.lstsq(A, rhs, rcond=None)
    centre = -sol[:3]
    radius = np.sqrt(centre @ centre - sol[3])
    return centre, np.eye(3) / radius


def ellipsoid_closed(x):
    D = design(x)
    S = D.T @ D
    S11, S12, S22 = S[:6, :6], S[:6, 6:], S[6:, 6:]
    linear = -np.linalg.solve(S22, S12.T)
    reduced = S11 + S12 @ linear
    C = np.zeros((6, 6))
    C[:3, :3] = [[-1, 1, 1], [1, -1, 1], [1, 1, -1]]
    C[3:, 3:] = -4 * np.eye(3)
    # The reduced matrix C^-1 S~ is not symmetric: a general eigen-solver.
    w, V = np.linalg.eig(np.linalg.solve(C, reduced))
    best, best_score = None, np.inf
    for i in range(6):
        if abs(w[i].imag) > 1e-9 * np.abs(w).max():
            continue
        v = V[:, i].real
        norm = v @ C @ v
        if norm <= 0:
            continue
        score = v @ reduced @ v / norm
        if score < best_score:
            best, best_score = v / np.sqrt(norm), score
    return quadric_to_ellipsoid(np.concatenate([best, linear @ best]))


def pack(centre, shape):
    return np.array([*centre, shape[0, 0], shape[1, 1], shape[2, 2], shape[1, 2], shape[0, 2], shape[0, 1]])


def unpack(p):
    a11, a22, a33, a23, a13, a12 = p[3:]
    return p[:3], np.array([[a11, a12, a13], [a12, a22, a23], [a13, a23, a33]])


def residual(p, x):
    centre, shape = unpack(p)
    return np.linalg.norm((x - centre) @ shape, axis=1) - 1.0


def jacobian(p, x):
    centre, shape = unpack(p)
    d = x - centre
    y = d @ shape
    yhat = y / np.linalg.norm(y, axis=1)[:, None]
    J = np.empty((len(x), 9))
    J[:, :3] = -(yhat @ shape)
    J[:, 3:6] = yhat * d
    J[:, 6] = yhat[:, 1] * d[:, 2] + yhat[:, 2] * d[:, 1]
    J[:, 7] = yhat[:, 0] * d[:, 2] + yhat[:, 2] * d[:, 0]
    J[:, 8] = yhat[:, 0] * d[:, 1] + yhat[:, 1] * d[:, 0]
    return J


def refine(x, centre, shape):
    sol = least_squares(residual, pack(centre, shape), jac=jacobian, args=(x,), method="lm", xtol=1e-14, ftol=1e-14, gtol=1e-14)
    centre, shape = unpack(sol.x)
    return centre, sqrtm_spd(shape @ shape)


def calibration(h, refine_it=True):
    x, c, s = normalise(h)
    centre, shape = ellipsoid_closed(x)
    if refine_it:
        centre, shape = refine(x, centre, shape)
    det = np.linalg.det(shape)
    mags = np.linalg.norm((x - centre) @ shape, axis=1)
    field = s / np.cbrt(det) * mags.mean()
    return {"offset": c + s * centre, "matrix": shape / np.cbrt(det), "field": field}


# ---------------------------------------------------------------- judgement


def empty_bins(h, centre):
    d = h - centre
    r = np.linalg.norm(d, axis=1)
    phi = np.degrees(np.arctan2(d[:, 1], d[:, 0]))
    theta = np.degrees(np.arcsin(np.clip(d[:, 2] / r, -1, 1)))
    i = np.minimum(((phi + 180) / 10).astype(int), 35)
    j = np.minimum(((theta + 90) / 10).astype(int), 17)
    return 648 - len(np.unique(j * 36 + i))


def axis_span(h):
    return float((h.max(axis=0) - h.min(axis=0)).sum())


def hull_volume(h):
    if len(h) > HULL_SAMPLES:
        h = h[:: -(-len(h) // HULL_SAMPLES)]
    try:
        return ConvexHull(h).volume
    except QhullError:
        return 0.0


def memberships(value, lo, mid, hi):
    s = 1.0 if value <= lo else (0.0 if value >= mid else (mid - value) / (mid - lo))
    m = 0.0 if value <= lo or value >= hi else ((value - lo) / (mid - lo) if value < mid else (hi - value) / (hi - mid))
    l = 0.0 if value <= mid else (1.0 if value >= hi else (value - mid) / (hi - mid))
    return np.array([s, m, l])


def rule_output(x, y, z):
    t = y + z - 0.5 * x
    return 0 if t >= 3 else (1 if t >= 1 else 2)


LEVELS = np.array([[x, y, z] for x in range(3) for y in range(3) for z in range(3)])
CONSEQUENTS = np.array([rule_output(*l) for l in LEVELS])


def fuzzy_error(xn, yn, zn):
    mu = [memberships(v, *bp) for v, bp in zip((xn, yn, zn), BREAKPOINTS)]
    w = mu[0][LEVELS[:, 0]] * mu[1][LEVELS[:, 1]] * mu[2][LEVELS[:, 2]]
    return 10 ** (w @ np.array(OUTPUTS)[CONSEQUENTS] / w.sum())


def sphere_grid(n):
    i = np.arange(n)
    z = 1 - (2 * i + 1) / n
    r = np.sqrt(np.maximum(1 - z * z, 0))
    phi = np.pi * (3 - np.sqrt(5)) * i
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def predicted_error(h, cal):
    shape = cal["matrix"] / cal["field"]
    radius = 1 / np.cbrt(np.linalg.det(shape))
    a = shape * radius
    x = (h - cal["offset"]) / radius
    p = pack(np.zeros(3), a)
    r = residual(p, x)
    J = jacobian(p, x)
    sigma2 = r @ r / (len(x) - 9)
    cov = np.linalg.inv(J.T @ J) * sigma2
    # Every term is quadratic in u: the six points ±x, ±y, ±z average it over the sphere exactly.
    u = np.vstack([np.eye(3), -np.eye(3)])
    xs = u @ np.linalg.inv(a).T
    m = len(u)
    D = np.zeros((m, 3, 9))
    D[:, :, :3] = -a[None, :, :]
    for k in range(3):
        D[:, k, 3 + k] = xs[:, k]
    for col, (i, j) in ((6, (1, 2)), (7, (0, 2)), (8, (0, 1))):
        D[:, i, col] = xs[:, j]
        D[:, j, col] = xs[:, i]
    B = np.zeros((m, 3, 4))
    B[:, :, 0] = u
    for k in range(3):
        B[:, :, 1 + k] = np.cross(np.eye(3)[k], u)
    Df, Bf = D.reshape(-1, 9), B.reshape(-1, 4)
    G = Df.T @ Df - (Bf.T @ Df).T @ np.linalg.solve(Bf.T @ Bf, Bf.T @ Df)
    return float(np.sqrt(max((G * cov).sum(), 0) / m))


def equal_area_grid(n=100):
    area = 4 * np.pi / n
    cap = np.arccos(1 - 2 / n)
    collars = max(round((np.pi - 2 * cap) / np.sqrt(area)), 1)
    width = (np.pi - 2 * cap) / collars
    cells, carry = [1], 0.0
    for i in range(collars):
        t0, t1 = cap + i * width, cap + (i + 1) * width
        ideal = 2 * np.pi * (np.cos(t0) - np.cos(t1)) / area + carry
        m = max(np.floor(ideal + 0.5), 1)
        carry = ideal - m
        cells.append(int(m))
    cells[-1] = max(cells[-1] + n - (sum(cells) + 1), 1)
    cells.append(1)
    bounds = 1 - 2 * np.cumsum(cells) / sum(cells)
    return np.array(cells), np.concatenate([[1.0], bounds])


def coverage(directions, n=100):
    cells, bounds = equal_area_grid(n)
    u = directions / np.linalg.norm(directions, axis=1)[:, None]
    zone = np.minimum(np.searchsorted(-bounds[1:], -u[:, 2], side="left"), len(cells) - 1)
    phi = np.arctan2(u[:, 1], u[:, 0]) + np.pi
    m = cells[zone]
    j = np.minimum((phi / (2 * np.pi) * m).astype(int), m - 1)
    first = np.concatenate([[0], np.cumsum(cells)[:-1]])
    return len(np.unique(first[zone] + j)) / n


def judge(h, cal):
    # The sphere fit's field, the mean distance from its centre, normalises Y and Z.
    x, c, s = normalise(h)
    sphere_centre, _ = sphere_closed(x)
    radius = np.linalg.norm(h - (c + s * sphere_centre), axis=1).mean()
    x_bins = empty_bins(h, cal["offset"])
    y = axis_span(h)
    z = hull_volume(h)
    xn, yn, zn = x_bins / 648, y / (6 * radius), z / (4 / 3 * np.pi * radius**3)
    directions = (h - cal["offset"]) @ cal["matrix"].T
    return {
        "x_empty_bins": int(x_bins),
        "y_span": y,
        "z_hull_volume": z,
        "fuzzy_error": float(fuzzy_error(xn, yn, zn)),
        "predicted_error": predicted_error(h, cal),
        "coverage": coverage(directions),
    }


def pipeline(h):
    cal = calibration(h)
    return cal, judge(h, cal)


def main():
    command, path = sys.argv[1], sys.argv[2]
    h = load(path)
    if command == "fit":
        closed = calibration(h, refine_it=False)
        cal, j = pipeline(h)
        out = {
            "closed_offset": closed["offset"].tolist(),
            "offset": cal["offset"].tolist(),
            "matrix": cal["matrix"].tolist(),
            "field": cal["field"],
            **j,
        }
        print(json.dumps(out))
    elif command == "time":
        reps = int(sys.argv[3])
        cal = calibration(h)
        x = normalise(h)[0]
        kernels = {
            "ellipsoid_closed": lambda: ellipsoid_closed(x),
            "fit_refined": lambda: calibration(h),
            "hull": lambda: hull_volume(h),
            "information_prediction": lambda: predicted_error(h, cal),
            "fit_refine_and_judge": lambda: pipeline(h),
        }
        # As timeit recommends and kernel_times does: the best of five batches' means,
        # the figure least disturbed by the rest of the machine.
        result = {}
        for name, f in kernels.items():
            f()
            best = float("inf")
            for _ in range(5):
                t0 = time.perf_counter()
                for _ in range(reps):
                    f()
                best = min(best, (time.perf_counter() - t0) / reps)
            result[name] = best
        print(json.dumps(result))
    else:
        sys.exit(f"unknown command {command}")


if __name__ == "__main__":
    main()
