"""`rmdb status` as text: one line per part of the daemon, from its status JSON. Parts the
JSON lacks (an older daemon, a driver without feedback) are left out, never guessed."""

from __future__ import annotations

MAX_LISTED_CHANNELS = 8   # a longer vector is summarised, not printed whole


def status_lines(st: dict) -> list[str]:
    ex, drv = st["executor"], st["driver"]
    layers = ", ".join(f"{k}={v or '-'}" for k, v in ex["layers"].items())
    lines = [f"daemon pid {st['pid']}, up {st['uptime_s']:.0f} s, {st['rss_mb']:.0f} MB, clock {st['clock']}"]
    if ex["holding"]:   # what the operator must know first: the robot holds, and why
        lines.append(f"HOLDING: {ex['hold_reason']}" + ("; `rmdb resume` (or a gesture) lifts it"
                                                       if ex.get("hold_sticky") else ""))
    lines += [
        f"driver {drv['backend']}: {drv['state']}, {drv['frames_written']} frames written, "
        f"{drv['frames_dropped']} dropped, {drv['errors']} errors"
        + (f", last error: {drv['last_error']}" if drv["last_error"] else ""),
        f"motion: {layers}",
    ]
    sched = st.get("scheduling")
    if sched:
        lines.append(_scheduling_line(sched))
    measured = st.get("measured", drv.get("measured", _ABSENT))
    if measured is not _ABSENT:
        if isinstance(ex.get("commanded"), dict):   # the two side by side, same parts
            lines.append(_state_line("commanded", ex["commanded"]))
        lines.append(_measured_line(measured))
    lines.append(f"ticks {ex['ticks']} at {ex['rate_hz']:g} Hz, {ex['missed']} missed; lateness p50 "
                 f"{ex['lateness_ms']['p50']:.2f} ms p99 {ex['lateness_ms']['p99']:.2f} ms; compute p99 "
                 f"{ex['compute_ms']['p99']:.3f} ms; {ex['clamped_ticks']} clamped ticks")
    guard = ex.get("stall_guard")
    if guard:
        lines.append(f"stall guard: {guard.get('stalls', 0)} stalls, longest {guard.get('longest_stall_s', 0):.2f} s"
                     + ("; STALLED NOW" if guard.get("stalled_now") else ""))
    wd = st.get("watchdog")
    if wd:
        lines.append(f"watchdog: systemd {'on' if wd.get('systemd') else 'off'}, "
                     f"{wd.get('tick_stalls', 0)} tick stalls")
    rules = st.get("rules")
    if rules:
        lines.append(f"rules: {rules.get('loaded', 0)} loaded, {rules.get('errors', 0)} files with errors, "
                     f"{rules.get('interactions', 0)} interactions, {rules.get('rule_errors', 0)} rule errors, "
                     f"{rules.get('overruns', 0)} overruns")
        for name, why in (rules.get("disabled") or {}).items():
            lines.append(f"rule disabled: {name}: {why}")
    ev = st.get("events")
    if ev:
        lines.append(f"events: {ev.get('waiting', 0)} waiting, {ev.get('refused', 0)} refused")
    il = st.get("interaction_log")
    if il:
        lines.append(f"interaction log {il['path'] or '(off)'}: {il['written']} written, {il['pending']} waiting, "
                     f"{il['failed_writes']} failed writes, {il['dropped']} dropped"
                     + (f", last error: {il['last_error']}" if il["last_error"] else ""))
    return lines


_ABSENT = object()


def _scheduling_line(sched: dict) -> str:
    """The event loop's scheduling in force, and why it is not what was asked when refused."""
    text = f"scheduling: {sched['policy']}" + (f" priority {sched['priority']}" if sched["priority"] else "")
    if sched.get("error"):
        text += f" (NOT real-time: {sched['error']})"
    elif sched["requested_priority"] == 0:
        text += " (executor.realtime_priority 0: off)"
    throttle = sched.get("throttling")
    if sched["priority"] and throttle:
        text += f"; RT throttling {throttle['max_share']:.0%} of a core"
    return text


def _measured_line(measured) -> str:
    """The driver's measured state (what it read back), next to the commanded one."""
    if measured is None:
        return "measured: - (the driver reads nothing back)"
    if isinstance(measured, dict):
        return _state_line("measured", measured)
    return f"measured: {_value_text(measured)}"


def _state_line(label: str, state: dict) -> str:
    parts = [f"{k} {_value_text(v)}" for k, v in state.items()]
    return f"{label}: " + (", ".join(parts) if parts else "-")


def _value_text(v) -> str:
    if isinstance(v, float):
        return f"{v:.3g}"
    if isinstance(v, (list, tuple)):
        if all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
            shown = ", ".join(f"{x:.3g}" for x in v[:MAX_LISTED_CHANNELS])
            more = f", ... ({len(v)} values)" if len(v) > MAX_LISTED_CHANNELS else ""
            return f"[{shown}{more}]"
        return f"{len(v)} items"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} {_value_text(x)}" for k, x in v.items()) + "}"
    return "-" if v is None else str(v)
