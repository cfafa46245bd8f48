"""Calibrate a fleet's folder of flight logs with Dask, into one table.

    python crates/magfit-py/examples/fleet.py LOGS [SCHEDULER] [-o fleet.csv] [--send-bytes]

Every flight log under LOGS (ULog .ulg, DataFlash .bin, ROS .bag, MCAP, and text tables
.csv/.txt) is read and calibrated by ``magfit.fit(magfit.read(path))`` — the analysis
``magfit fit`` does, path choice and all — on a Dask cluster: a local one of two
single-threaded workers (``LocalCluster(n_workers=2, threads_per_worker=1)``), or the
scheduler whose address is given (``tcp://HOST:8786``; the same code: its workers need
magfit installed and must see LOGS, or ``--send-bytes`` ships each log's bytes with its
task).

Each compass of a log with several is calibrated on its own (``instance=N``), so that one
that cannot be calibrated (too few readings) leaves an ``error`` row and not a lost log.
The table has one row per log and compass: file, vehicle, instance, device id, the path
taken, offsets, matrix (row by row), verdict and predicted error, written as CSV.

The vehicle is the folder a log is in, relative to LOGS (``LOGS/<vehicle>/<log>``, as
fleets usually keep them); a log directly in LOGS has none. magfit's readers give no
vehicle serial (PX4's ``sys_uuid`` or ArduPilot's ``SYSID_THISMAV`` are not read), so the
folder is what names it.

A compass "moved" when its calibration differs from the same compass's (the same vehicle,
instance and device id) in the vehicle's previous log, taken in the order of the file
names, by more than the predicted error of either: the difference is the full-sphere
vector error ε between the two calibrations (``magfit.vector_error``), and the predicted
error is ε (``predicted_error``, the sphere path) or the predicted heading error in
radians (the vehicle and attitude paths). The ``moved`` column says so, and the ones that
moved are printed.
"""

import argparse
import csv
import math
import pathlib
import sys
from typing import Any, Optional, Union

from dask.distributed import Client, LocalCluster

import magfit

LOGS = {".ulg", ".bin", ".bag", ".mcap", ".csv", ".txt"}

COLUMNS = [
    "file", "vehicle", "instance", "device_id", "path",
    "offset_x", "offset_y", "offset_z",
    "m11", "m12", "m13", "m21", "m22", "m23", "m31", "m32", "m33",
    "field", "verdict", "predicted_error", "predicted_heading_error_deg", "moved", "change", "error",
]


Answer = Union[magfit.Report, str]


def calibrate(log: Union[str, tuple[str, bytes]]) -> list[tuple[Optional[int], Optional[int], Answer]]:
    """On a worker: each compass of one log (a path, or its name and bytes) with its
    instance, device id and report, or why it has none (a compass that cannot be
    calibrated does not hide the others)."""
    try:
        recording = magfit.read(log) if isinstance(log, str) else magfit.read(log[1], name=log[0])
    except magfit.MagfitError as e:
        return [(None, None, str(e))]
    compasses = recording.magnetometers
    out: list[tuple[Optional[int], Optional[int], Answer]] = []
    for m in compasses:
        try:
            answer: Answer = magfit.fit(recording, instance=m.instance) if len(compasses) > 1 else magfit.fit(recording)
        except magfit.MagfitError as e:
            answer = str(e)
        out.append((m.instance if len(compasses) > 1 else None, m.device_id, answer))
    return out


def tolerance(report: magfit.Report) -> Optional[float]:
    """The calibration's predicted error as a vector error ε."""
    if report.predicted_error is not None:
        return report.predicted_error
    if report.predicted_heading_error_deg is not None:
        return math.radians(report.predicted_heading_error_deg)
    return None


def rows(file: str, vehicle: str, compasses: list[tuple[Optional[int], Optional[int], Answer]]) -> list[dict[str, Any]]:
    """The table's rows of one log: one per compass."""
    out = []
    for instance, device_id, answer in compasses:
        row: dict[str, Any] = {"file": file, "vehicle": vehicle, "instance": instance, "device_id": device_id}
        if isinstance(answer, str):
            row["error"] = answer
            out.append(row)
            continue
        cal = answer.calibration
        row.update({
            "path": answer.path, "verdict": answer.verdict, "predicted_error": answer.predicted_error,
            "predicted_heading_error_deg": answer.predicted_heading_error_deg, "_report": answer,
        })
        if cal is not None:
            row.update(zip(["offset_x", "offset_y", "offset_z"], cal.offset.tolist()))
            row.update(zip(COLUMNS[8:17], cal.matrix.ravel().tolist()))
            row["field"] = cal.field
        out.append(row)
    return out


def flag_moved(table: list[dict[str, Any]]) -> None:
    """Mark each compass whose calibration moved since the vehicle's previous log."""
    last: dict[tuple[Any, ...], dict[str, Any]] = {}
    for row in sorted(table, key=lambda r: r["file"]):
        report = row.get("_report")
        if report is None or report.calibration is None or not row["vehicle"]:
            continue
        key = (row["vehicle"], row["instance"], row["device_id"])
        before = last.get(key)
        last[key] = row
        if before is None:
            continue
        change = magfit.vector_error(report.calibration, before["_report"].calibration)
        limits = [t for t in (tolerance(report), tolerance(before["_report"])) if t is not None]
        row["change"] = change
        row["moved"] = bool(limits) and change > max(limits)


def fleet(folder: pathlib.Path, client: Client, send_bytes: bool = False) -> list[dict[str, Any]]:
    """The table of every log under `folder`, calibrated on `client`'s cluster."""
    logs = sorted(p for p in folder.rglob("*") if p.is_file() and p.suffix.lower() in LOGS)
    tasks = [(str(p), p.read_bytes()) if send_bytes else str(p) for p in logs]
    answers = client.gather(client.map(calibrate, tasks, pure=False))  # type: ignore[no-untyped-call]
    table: list[dict[str, Any]] = []
    for p, answer in zip(logs, answers):
        vehicle = "/".join(p.relative_to(folder).parent.parts)
        table += rows(str(p.relative_to(folder)), vehicle, answer)
    flag_moved(table)
    return table


def write_csv(table: list[dict[str, Any]], out: Any) -> None:
    w = csv.DictWriter(out, fieldnames=COLUMNS, extrasaction="ignore")
    w.writeheader()
    for row in table:
        w.writerow({k: "" if row.get(k) is None else row.get(k) for k in COLUMNS})


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("logs", type=pathlib.Path, help="the folder of flight logs (LOGS/<vehicle>/<log>)")
    ap.add_argument("scheduler", nargs="?", help="a Dask scheduler's address (default: a local cluster of 2)")
    ap.add_argument("--send-bytes", action="store_true", help="ship each log's bytes to the workers")
    ap.add_argument("-o", "--output", type=pathlib.Path, help="the CSV file (default: standard output)")
    args = ap.parse_args()
    if args.scheduler:
        with Client(args.scheduler) as client:  # type: ignore[no-untyped-call]
            table = fleet(args.logs, client, args.send_bytes)
    else:
        # (dask.distributed's constructors have no type annotations.)
        with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster:  # type: ignore[no-untyped-call]
            with Client(cluster) as client:  # type: ignore[no-untyped-call]
                table = fleet(args.logs, client, args.send_bytes)
    if args.output:
        with open(args.output, "w", newline="") as f:
            write_csv(table, f)
    else:
        write_csv(table, sys.stdout)
    for row in table:
        if row.get("moved"):
            print(f"moved: {row['vehicle']} compass {row['instance']} (device {row['device_id']}) in "
                  f"{row['file']}: ε {row['change']:.4f} since the previous log", file=sys.stderr)


if __name__ == "__main__":
    main()
