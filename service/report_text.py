"""A diagnosis report as a readable table (the default output of ``sidebands diagnose``)."""

from __future__ import annotations

from diagnostics.report import DiagnosisReport, Evidence

#: Where the speed came from, as the report says it.
SPEED_SOURCES = {"tachometer": "the tachometer", "declared": "the declared operating point"}


def _evidence_text(e: Evidence) -> str:
    """One evidence entry: a line's order, label and SNR, or the summed power of several."""
    if e.kind == "summed-power":
        p = "" if e.p_noise is None else f" (noise p {e.p_noise:.1g})"
        return f"{e.family}: {e.snr_db:.0f} dB{p}"
    return f"{e.order:.3f} ({e.family}, {e.snr_db:.0f} dB)"


def format_report(report: DiagnosisReport) -> str:
    """A readable table of a diagnosis report."""
    r, o = report.record, report.orders
    speed = SPEED_SOURCES[r.speed_source]
    if r.speed_method and r.speed_method not in SPEED_SOURCES:
        speed += f", {r.speed_method}"          # refined or tracked from the mesh lines
    if r.speed_hz is not None:
        speed += f" ({r.speed_hz:.5g} rev/s)"
    lines = [f"record: {r.source or '-'} ({r.format}), {r.duration_s:.2f} s at {r.sample_rate_hz:g} Hz, "
             f"{r.revolutions:g} {r.reference_shaft} revolutions, speed from {speed}",
             f"orders: mesh {o.mesh:g}, sun {o.sun:.4f}, ring {o.ring:.4f}, planet {o.planet:.4f}, "
             f"planet pass {o.planet_pass:g}"]
    if report.attributions:
        lines.append(f"{'source':<8} {'planet':>6} {'confidence':>10}  {'modulation':<10} evidence")
        for a in report.attributions:
            ev = "; ".join(_evidence_text(e) for e in a.evidence[:3])
            split = (f" [coincides with {' and '.join(a.coincides_with)}"
                     f"{': decided by the ' + a.decided_by if a.decided_by else ': split'}]"
                     if a.coincides_with else "")
            lines.append(f"{a.source:<8} {a.planet if a.planet else '-':>6} "
                         f"{100 * a.confidence:9.1f}%  {a.modulation:<10} {ev}{split}")
    elif report.unjudged:
        lines.append(f"verdict: {report.healthy_qualification or 'no member judged faulty'}")
    else:
        lines.append("verdict: healthy - no member judged faulty")
    for u in report.unjudged:
        lines.append(f"cannot be judged: {u.member} - {u.reason}")
    for k in report.known_lines:
        if k.explains or k.snr_db is not None:
            snr = "" if k.snr_db is None else f", {k.snr_db:.0f} dB"
            took = f"; explains {', '.join(k.explains)}" if k.explains else ""
            lines.append(f"known line: {k.order:.3f} {k.label} ({k.source}{snr}){took}")
    lines += [f"ambiguity: {a}" for a in report.ambiguities]
    lines += [f"warning: {w}" for w in report.warnings]
    lines.append("indicators: " + ", ".join(f"{k} {v:.4g}" for k, v in report.indicators.items()))
    return "\n".join(lines)
