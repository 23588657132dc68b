"""Summaries of repeated measurements: median with its spread (min, max, n)."""

import statistics


def summary(values, digits: int = 4) -> dict:
    """{"median", "min", "max", "n"} of a non-empty sequence of numbers, rounded to digits
    significant figures."""
    vals = [float(v) for v in values]
    if not vals:
        raise ValueError("no values to summarise")
    return {
        "median": _round(statistics.median(vals), digits),
        "min": _round(min(vals), digits),
        "max": _round(max(vals), digits),
        "n": len(vals),
    }


def percentile(values, q: float) -> float:
    """q-th percentile (0..100) by nearest rank."""
    vals = sorted(values)
    k = max(0, min(len(vals) - 1, round(q / 100.0 * (len(vals) - 1))))
    return vals[k]


def _round(x: float, digits: int) -> float:
    return float("%.*g" % (digits, x))
