"""How long the report page takes: `modcal report` on a Panda calibration of 10,000 simulated full
poses (and 2,000 held out), as a user runs it (a fresh process, imports included), and the page
building alone. Prints a table; asserts nothing.

    python benchmarks/bench_report.py              # 10,000 rows, three runs (about a minute)
    python benchmarks/bench_report.py --rows 2000  # another size
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from modcal_pin import (
    IdentifyOptions,
    Problem,
    apply_errors,
    error_layout,
    evaluate,
    identify,
    load_model,
    random_configurations,
    random_errors,
    simulate_measurements,
)
from modcal_pin.output.report import report_dict
from modcal_pin.view.report_file import read_report
from modcal_pin.view.report_page import figures, report_page

NOISE_M, NOISE_RAD = 5e-5, 1e-4


def panda_report(rows: int, held_out: int) -> dict:
    """The report of a Panda calibration from ``rows`` simulated full poses (1 mm / 1 mrad
    errors)."""
    model = load_model("panda", ["panda_hand_tcp"])
    rng = np.random.default_rng(0)
    layout = error_layout(model, tool=False)
    truth = apply_errors(model, random_errors(layout, rng, 1e-3, 1e-3))
    data = simulate_measurements(
        truth, random_configurations(model, rows, rng), rng, "pose", NOISE_M, NOISE_RAD
    )
    valid = simulate_measurements(
        truth, random_configurations(model, held_out, rng), rng, "pose", NOISE_M, NOISE_RAD
    )
    result = identify(
        Problem(model, data, layout), IdentifyOptions(noise_m=NOISE_M, noise_rad=NOISE_RAD)
    )
    validation = (
        evaluate(model, valid, registration=result.registration.before),
        evaluate(result.fit.calibrated, valid, registration=result.registration.fitted),
    )
    return report_dict(result, validation, data=data, held_out=valid)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=10_000)
    parser.add_argument("--held-out", type=int, default=2_000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="modcal-bench-report-") as tmp:
        report_path, page_path = Path(tmp) / "report.json", Path(tmp) / "report.html"
        report_path.write_text(json.dumps(panda_report(args.rows, args.held_out)))
        command = [
            sys.executable,
            "-m",
            "modcal_pin.cli",
            "report",
            str(report_path),
            "-o",
            str(page_path),
        ]
        whole = []
        for _ in range(args.repeats):
            started = time.perf_counter()
            subprocess.run(command, check=True, capture_output=True)
            whole.append(time.perf_counter() - started)
        report = read_report(report_path)
        building = []
        for _ in range(args.repeats):
            started = time.perf_counter()
            page = report_page(report)
            building.append(time.perf_counter() - started)
        print(
            f"Panda, {args.rows} calibration + {args.held_out} held-out rows (full poses); "
            f"report JSON {report_path.stat().st_size / 1e6:.1f} MB"
        )
        print(f"| what | time (median of {args.repeats}) |")
        print("|---|---|")
        print(f"| `modcal report` (a fresh process) | {statistics.median(whole):.2f} s |")
        print(f"| page building alone (in process) | {statistics.median(building):.2f} s |")
        print(f"page: {len(page.encode('utf-8')) / 1e6:.2f} MB, {len(figures(report))} figures")
    return 0


if __name__ == "__main__":
    sys.exit(main())
