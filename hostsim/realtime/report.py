"""Text lines of the real-time statistics (hostsim/realtime/stats.py), for summaries.

Times in microseconds; 'p99' is the 99th percentile.
"""


def _dist(d) -> str:
    if not d:
        return "none"
    return "min %(min).0f, median %(median).0f, p99 %(p99).0f, max %(max).0f us (%(count)d)" % d


def format_controller(c: dict) -> str:
    """The line of a real-time run's controller result."""
    return "controller: phase %s, %d cycles tracked, %d overruns%s" % (
        c["phase"],
        c["tracked_cycles"],
        c["overruns"],
        ", stop: " + c["stop_reason"] if c["stop_reason"] else "",
    )


def format_drive(d: dict) -> str:
    """The line of one drive's result in a real-time run."""
    return (
        "drive %(node_id)d: %(nmt_state)s, %(cia402_state)s, stage %(power_stage)s, "
        "rod %(rod_length_mm).1f mm" % d
    )


def format_stats(stats: dict, label: str = "") -> list[str]:
    """Lines for one side's statistics."""
    prefix = label + " " if label else ""
    lines = [
        "%sframes: %d sent, %d received, %d send errors; deadlines: %d steps, %d missed, "
        "latest %d us"
        % (
            prefix,
            stats["frames_sent"],
            stats["frames_received"],
            stats["send_errors"],
            stats["steps"],
            stats["deadline_misses"],
            stats["max_lateness_us"],
        ),
        "%sSYNC period (at %s): %s"
        % (prefix, stats["sync_measured_at"], _dist(stats["sync_period_us"])),
    ]
    for node, dist in sorted((stats["sync_to_tpdo1_us"] or {}).items()):
        lines.append("%sSYNC to TPDO1 of drive %s: %s" % (prefix, node, _dist(dist)))
    return lines


def format_realtime(realtime: dict) -> list[str]:
    """Lines for a two-sided run's `realtime` object (hostsim/realtime/stats.py combine)."""
    lines = []
    for role in ("controller", "drives"):
        side = realtime.get(role)
        if side is None:
            lines.append("%s: no result (the process failed)" % role)
            continue
        lines.extend(format_stats(side["stats"], role + ":"))
    lost = realtime.get("frames_lost")
    if lost is not None:
        lines.append(
            "frames lost: %(controller_to_drives)d controller to drives, "
            "%(drives_to_controller)d drives to controller" % lost
        )
    return lines
