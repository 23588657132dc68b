"""Human-readable summary of a run (the JSON form is RunResult.as_dict()).

The injected faults (`injected`, hostsim/faults/outcome.py) get a table: spec, injection,
detection (s), EMCY code, stop category, safe (s), overtravel beyond the hard stroke (mm),
peak rod force after the injection (N), then one line each saying what detected it.
"""


def _fmt(value, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def _angles(values) -> str:
    return ", ".join("%.1f" % v for v in values)


def format_summary(result: dict) -> str:
    lines = []
    head = "exohil run: scenario %s, %s plant, %s friction, seed %d, %.3f s simulated" % (
        result["scenario"],
        result["plant"],
        result["friction"],
        result["seed"],
        result["sim_time_s"],
    )
    if result["interrupted"]:
        head += " (INTERRUPTED)"
    lines.append(head)
    lines.append("")
    lines.append("rod  rms err mm  max err mm  peak torque mNm  peak force N  length mm (min..max)")
    for rod in result["rods"]:
        lines.append(
            "%3d  %10s  %10s  %15s  %12s  %8s..%-8s"
            % (
                rod["rod"],
                _fmt(rod["rms_error_mm"], ".4f"),
                _fmt(rod["max_error_mm"], ".4f"),
                _fmt(rod["peak_torque_mNm"], ".1f"),
                _fmt(rod["peak_force_N"], ".1f"),
                _fmt(rod["min_length_mm"], ".2f"),
                _fmt(rod["max_length_mm"], ".2f"),
            )
        )
    reference = result.get("reference_posture")
    if reference:
        lines.append(
            "reference posture (alpha, beta, gamma) deg: min %s, max %s"
            % (_angles(reference["min_deg"]), _angles(reference["max_deg"]))
        )
    platform = result.get("platform")
    if platform:
        lines.append(
            "platform (alpha, beta, gamma) deg: min %s, max %s; peak internal force %.1f N"
            % (
                _angles(platform["min_posture_deg"]),
                _angles(platform["max_posture_deg"]),
                platform["peak_internal_force_N"],
            )
        )
        error = platform.get("posture_error_deg")
        if error:
            lines.append(
                "posture error vs reference: max %.2f deg, rms %.2f deg"
                % (error["max"], error["rms"])
            )
    bus = result["bus"]
    lines.append("")
    lines.append(
        "bus: %d frames, load %.1f %% of %d bit/s, SYNC period %s..%s us, %d rejected frames"
        % (
            bus["frames"],
            bus["load_pct"],
            bus["bitrate"],
            _fmt(bus["sync_period_us_min"], "d"),
            _fmt(bus["sync_period_us_max"], "d"),
            bus["rejected_frames"],
        )
    )
    rtf = result["realtime_factor"]
    lines.append(
        "time: %.3f s wall, real-time factor %s, controller phase %s, %d cycles"
        % (result["wall_time_s"], _fmt(rtf, ".2f"), result["controller_phase"], result["cycles"])
    )
    controller = result.get("controller")
    if controller and (controller["overruns"] or controller["stale_rods"]):
        lines.append(
            "controller: %d overruns, %d stale rod samples"
            % (controller["overruns"], controller["stale_rods"])
        )
    cost = result["cost_us_per_cycle"]
    lines.append("cost per cycle (us): " + ", ".join("%s %.1f" % (k, v) for k, v in cost.items()))
    bus_errors = [
        (bus.get(key) or 0, text)
        for key, text in (
            ("corrupted_frames", "corrupted frames"),
            ("error_frames", "error frames"),
            ("bus_off_events", "bus-off events"),
            ("discarded_frames", "frames discarded (bus off or power lost)"),
        )
    ]
    if any(n for n, _ in bus_errors):
        lines.append("bus errors: " + ", ".join("%d %s" % (n, text) for n, text in bus_errors))
    injected = result.get("injected") or []
    if injected:
        lines.extend(_injected_table(injected))
    if result["faults"]:
        lines.append("faults:")
        for fault in result["faults"]:
            code = "" if fault["code"] is None else " 0x%04X" % fault["code"]
            when = "" if fault["time_s"] is None else " at %.4f s" % fault["time_s"]
            lines.append("  %s%s: %s%s" % (fault["source"], code, fault["text"], when))
    else:
        lines.append("faults: none")
    return "\n".join(lines)


def _injected_table(injected) -> list[str]:
    lines = [
        "injected faults:",
        "  %-28s %9s %9s %6s %4s %9s %9s %9s"
        % ("spec", "inject s", "detect s", "code", "cat", "safe s", "over mm", "force N"),
    ]
    for item in injected:
        code = "-" if item["code"] is None else "0x%04X" % item["code"]
        lines.append(
            "  %-28s %9s %9s %6s %4s %9s %9s %9s"
            % (
                item["spec"],
                _fmt(item["t_inject_s"], ".4f"),
                _fmt(item["t_detect_s"], ".4f") if item["detected"] else "never",
                code,
                _fmt(item["stop_category"], "d"),
                _fmt(item["t_safe_s"], ".4f"),
                _fmt(item["max_overtravel_mm"], ".2f"),
                _fmt(item["max_force_N"], ".1f"),
            )
        )
    for item in injected:
        if item["detected_by"]:
            lines.append("  %s: detected by %s" % (item["spec"], item["detected_by"]))
        elif item["t_inject_s"] is None:
            lines.append("  %s: not injected (the run ended first)" % item["spec"])
        else:
            lines.append("  %s: NOT DETECTED" % item["spec"])
    return lines
