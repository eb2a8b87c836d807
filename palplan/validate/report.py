"""Render a validation report: a text table, or one JSON document."""

from __future__ import annotations

import json
import math

from palplan.validate.run import ValidationReport


def report_text(report: ValidationReport) -> str:
    edits = "".join(f" {name}={json.dumps(value)}" for name, value in report.cell_edits.items())
    lines = [f"palplan validate: {report.trajectory_path} ({report.samples} samples, {report.duration:.3f} s) "
             f"against {report.cell_path}" + (f" with{edits}" if edits else "")]
    lines += ["  " + check.line() for check in report.checks]
    if report.skipped:
        lines.append(f"  skipped: {report.skipped}")
    failed = sum(not c.ok for c in report.checks)
    lines.append(f"  {'PASS' if report.ok else 'FAIL'}: {len(report.checks) - failed} passed, {failed} failed")
    return "\n".join(lines)


def _number(value: float) -> float | None:
    return value if math.isfinite(value) else None


def report_json(report: ValidationReport) -> str:
    document = {
        "trajectory": report.trajectory_path, "cell": report.cell_path, "cell_edits": report.cell_edits,
        "samples": report.samples,
        "duration_s": report.duration, "ok": report.ok, "skipped": report.skipped or None,
        "checks": [{"name": c.name, "ok": c.ok, "worst": _number(c.worst), "limit": _number(c.limit),
                    "unit": c.unit, "where": c.where, "tolerance": c.tolerance} for c in report.checks],
    }
    return json.dumps(document, indent=1)
