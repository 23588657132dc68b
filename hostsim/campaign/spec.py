"""A campaign file and its cases: each case is one `exohil run` argument list.

    [campaign]
    seed = 14                  # campaign seed: the streams of [sample] (default 0)
    base = "--scenario lumbar --duration 1"   # `exohil run` options of every case
    repeat = 1                 # cases per grid point, each with its own samples
    timeout_s = 600            # per case, wall-clock seconds (default: none)
    group_by = ["fault"]       # axes whose labels make a summary group (default: all but seed)
    worst = "safe_ms_max"      # the figure that ranks a group's cases (summary.py)
    exclude = [{ fault = "push-trunk", setting = "independent" }]

    [sample]                   # drawn for each case; "{name}" in any option text uses it
    t_ms = { integers = [600, 2499] }          # inclusive
    x = { uniform = [0.2, 0.8], decimals = 3 }
    k = { choice = ["a", "b"] }

    [axes]                     # the grid, every combination, first axis slowest
    seed = { range = [0, 20] }                 # a run option: --seed 0 .. --seed 19
    strap-stiffness = [20000, 50000]           # a run option: its values
    fault = { drop = "drop:0x18{rod}@{t_ms}ms+300ms", none = [] }  # labelled values
    setting = { coupled = "--plant coupled", independent = "--plant independent" }
                               # not a run option: labelled option strings

A placeholder is {name}, or {name+N}, {name-N}, {name*N} for a number N ("--duration
{t+1.2}"). The samples of a case come from numpy SeedSequence(campaign seed, spawn_key=the
case's axis labels and repeat number), so a case keeps its samples when other axis values
are added. The case id is a hash of the argument list: the same case has the same id in
every run of the file, which --resume relies on. `Campaign.check` parses every case with
the `run` parser before anything runs.
"""

import dataclasses
import hashlib
import itertools
import re
import shlex
import tomllib
import zlib

import numpy as np

CAMPAIGN_KEYS = {"seed", "base", "repeat", "timeout_s", "group_by", "worst", "exclude", "name"}
# a case's summary is its row: options that write elsewhere, change the output or leave
# lockstep (real time, buses) have no place
FORBIDDEN = {
    "log": "--log",
    "record": "--record",
    "plot": "--plot",
    "mirror": "--mirror",
    "json": "--json",
    "no_progress": "--no-progress",
    "realtime": "--realtime",
    "interface": "-i/--interface",
    "channel": "-c/--channel",
    "bus_kwargs": "--bus-kwargs",
    "allow_non_loopback": "--allow-non-loopback",
    "bus_timeout": "--bus-timeout",
    "rt_priority": "--rt-priority",
    "sync_timeout_cycles": "--sync-timeout-cycles",
}
_PLACEHOLDER = re.compile(r"\{([A-Za-z_][A-Za-z0-9_]*)(?:([-+*])([0-9.]+(?:[eE][-+]?[0-9]+)?))?\}")


class CampaignError(Exception):
    """The file cannot make a campaign: one line saying why."""


def text(value) -> str:
    """A value as an option's text: 20000.0 as "20000", True as "true"."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        r = repr(value)
        return r[:-2] if r.endswith(".0") else r
    return str(value)


@dataclasses.dataclass(frozen=True)
class Sampler:
    name: str
    kind: str  # integers, uniform or choice
    params: tuple
    decimals: int = 6

    def draw(self, rng: np.random.Generator):
        if self.kind == "integers":
            lo, hi = self.params
            return int(rng.integers(lo, hi + 1))
        if self.kind == "uniform":
            lo, hi = self.params
            return round(float(rng.uniform(lo, hi)), self.decimals)
        return self.params[int(rng.integers(len(self.params)))]


@dataclasses.dataclass(frozen=True)
class Axis:
    name: str
    option: str | None  # the run option ("--seed"), or None: values are option strings
    items: tuple  # (label, value) pairs

    def args(self, value) -> list[str]:
        if self.option is None:
            parts = value if isinstance(value, list) else [value]
            return [token for part in parts for token in shlex.split(str(part))]
        if value is True:
            return [self.option]
        if value is False or value == "" or value == []:
            return []
        if isinstance(value, list):
            return [a for item in value for a in (self.option, text(item))]
        return [self.option, text(value)]


@dataclasses.dataclass(frozen=True)
class Case:
    index: int
    case_id: str
    args: tuple[str, ...]
    axes: dict  # axis name -> label
    samples: dict  # sample name -> value
    repeat: int
    group: str

    def command(self) -> str:
        return "exohil run " + shlex.join(self.args)

    def payload(self) -> dict:
        """What a worker needs (plain data: it crosses process and machine boundaries)."""
        return {
            "case_id": self.case_id,
            "case_index": self.index,
            "group": self.group,
            "repeat": self.repeat,
            "args": list(self.args),
            "axes": dict(self.axes),
            "samples": dict(self.samples),
        }


@dataclasses.dataclass
class Campaign:
    path: str
    seed: int
    base: tuple[str, ...]
    repeat: int
    timeout_s: float | None
    axes: list[Axis]
    samplers: list[Sampler]
    group_by: list[str]
    worst: str | None
    exclude: list[dict]

    def cases(self) -> list[Case]:
        out = []
        seen: dict[str, int] = {}
        for point in itertools.product(*(axis.items for axis in self.axes)):
            labels = {axis.name: label for axis, (label, _) in zip(self.axes, point, strict=True)}
            if any(_matches(rule, labels) for rule in self.exclude):
                continue
            key = tuple(zlib.crc32(f"{n}={lab}".encode()) for n, lab in labels.items())
            for r in range(self.repeat):
                seq = np.random.SeedSequence(self.seed, spawn_key=key + (r,))
                rng = np.random.default_rng(seq)
                samples = {s.name: s.draw(rng) for s in self.samplers}
                raw = list(self.base)
                for axis, (_, value) in zip(self.axes, point, strict=True):
                    raw += axis.args(value)
                args = tuple(substitute(a, samples) for a in raw)
                digest = hashlib.blake2b("\0".join(args).encode(), digest_size=6).hexdigest()
                n = seen.get(digest, 0)
                seen[digest] = n + 1
                case_id = digest if n == 0 else f"{digest}-{n + 1}"
                group = " ".join(f"{g}={labels[g]}" for g in self.group_by) or "all"
                out.append(Case(len(out), case_id, args, labels, samples, r, group))
        return out

    def check(self, cases: list[Case]) -> None:
        """Parse every case as `exohil run` would; the first that does not parse is the
        error (nothing has run yet)."""
        from hostsim.campaign.case import parse_case
        from hostsim.cli.main import UsageError, run_parser

        defaults = run_parser().parse_args([])
        for case in cases:
            try:
                ns, _, _ = parse_case(list(case.args))
            except UsageError as exc:
                raise CampaignError(f"case {_describe(case)}: {exc}") from None
            for attr, option in FORBIDDEN.items():
                if getattr(ns, attr, None) != getattr(defaults, attr, None):
                    raise CampaignError(
                        f"case {_describe(case)}: {option} has no place in a campaign "
                        "(each case's summary is its row; replay a case to log it)"
                    )


def _describe(case: Case) -> str:
    where = ", ".join(f"{k}={v}" for k, v in case.axes.items())
    return f"{case.index} ({where})" if where else str(case.index)


def _matches(rule: dict, labels: dict) -> bool:
    for name, want in rule.items():
        options = want if isinstance(want, list) else [want]
        if labels[name] not in [text(o) for o in options]:
            return False
    return True


def substitute(arg: str, samples: dict) -> str:
    def replace(m: re.Match) -> str:
        name, op, operand = m.groups()
        value = samples[name]
        if op is None:
            return text(value)
        number = float(operand) if any(c in operand for c in ".eE") else int(operand)
        result = {"+": value + number, "-": value - number, "*": value * number}[op]
        if isinstance(result, float):
            result = round(result, 9)
        return text(result)

    return _PLACEHOLDER.sub(replace, arg)


def load(path: str) -> Campaign:
    """Read and check a campaign file's structure (CampaignError: one line)."""
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except OSError as exc:
        raise CampaignError(f"cannot read {path}: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise CampaignError(f"{path} is not valid TOML: {exc}") from None
    unknown = set(data) - {"campaign", "axes", "sample"}
    if unknown:
        raise CampaignError(
            f"unknown table(s) {', '.join(sorted(unknown))}: use campaign, axes, sample"
        )
    head = _table(data.get("campaign", {}), "[campaign]")
    bad = set(head) - CAMPAIGN_KEYS
    if bad:
        raise CampaignError(
            f"[campaign]: unknown key(s) {', '.join(sorted(bad))}; "
            f"known: {', '.join(sorted(CAMPAIGN_KEYS))}"
        )
    seed = head.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise CampaignError(f"[campaign] seed must be a non-negative integer: {seed!r}")
    repeat = head.get("repeat", 1)
    if not isinstance(repeat, int) or isinstance(repeat, bool) or repeat < 1:
        raise CampaignError(f"[campaign] repeat must be a positive integer: {repeat!r}")
    timeout = head.get("timeout_s")
    if timeout is not None and (
        isinstance(timeout, bool) or not isinstance(timeout, int | float) or timeout <= 0
    ):
        raise CampaignError(f"[campaign] timeout_s must be a positive number: {timeout!r}")
    base = _options(head.get("base", []), "[campaign] base")

    from hostsim.campaign.case import run_options

    options = run_options()
    samplers = [
        _sampler(name, spec) for name, spec in _table(data.get("sample", {}), "[sample]").items()
    ]
    axes = [
        _axis(name, spec, options) for name, spec in _table(data.get("axes", {}), "[axes]").items()
    ]
    names = [a.name for a in axes]
    group_by = head.get("group_by", [n for n in names if n != "seed"])
    if not isinstance(group_by, list) or not all(g in names for g in group_by):
        raise CampaignError(
            f"[campaign] group_by must list axes of [axes] ({', '.join(names)}): {group_by!r}"
        )
    exclude = head.get("exclude", [])
    if not isinstance(exclude, list) or not all(isinstance(r, dict) for r in exclude):
        raise CampaignError("[campaign] exclude must be a list of tables {axis = label}")
    labels = {a.name: {label for label, _ in a.items} for a in axes}
    for rule in exclude:
        for name, want in rule.items():
            if name not in labels:
                raise CampaignError(f"[campaign] exclude names no axis {name!r}")
            for w in want if isinstance(want, list) else [want]:
                if text(w) not in labels[name]:
                    raise CampaignError(f"[campaign] exclude: axis {name} has no value {w!r}")
    worst = head.get("worst")
    if worst is not None and not isinstance(worst, str):
        raise CampaignError(f"[campaign] worst must name a figure: {worst!r}")
    sample_names = {s.name for s in samplers}
    used = set()
    for arg in list(base) + [str(v) for a in axes for _, value in a.items for v in _flat(value)]:
        for m in _PLACEHOLDER.finditer(arg):
            used.add(m.group(1))
    missing = used - sample_names
    if missing:
        raise CampaignError(
            f"placeholder {{{sorted(missing)[0]}}} names no value of [sample] "
            f"({', '.join(sorted(sample_names)) or 'none'})"
        )
    return Campaign(path, seed, base, repeat, timeout, axes, samplers, group_by, worst, exclude)


def _flat(value):
    return value if isinstance(value, list) else [value]


def _table(value, where: str) -> dict:
    if not isinstance(value, dict):
        raise CampaignError(f"{where} must be a table")
    return value


def _options(value, where: str) -> tuple[str, ...]:
    if isinstance(value, str):
        try:
            return tuple(shlex.split(value))
        except ValueError as exc:
            raise CampaignError(f"{where}: {exc}") from None
    if isinstance(value, list) and all(isinstance(v, str) for v in value):
        return tuple(value)
    raise CampaignError(f"{where} must be a string of options or a list of strings")


def _sampler(name: str, spec) -> Sampler:
    where = f"[sample] {name}"
    if not isinstance(spec, dict) or len(set(spec) & {"integers", "uniform", "choice"}) != 1:
        raise CampaignError(
            f"{where} must be {{integers = [lo, hi]}}, {{uniform = [lo, hi]}} or {{choice = [...]}}"
        )
    extra = set(spec) - {"integers", "uniform", "choice", "decimals"}
    if extra:
        raise CampaignError(f"{where}: unknown key(s) {', '.join(sorted(extra))}")
    if "choice" in spec:
        values = spec["choice"]
        if not isinstance(values, list) or not values:
            raise CampaignError(f"{where}: choice must be a non-empty list")
        return Sampler(name, "choice", tuple(values))
    kind = "integers" if "integers" in spec else "uniform"
    bounds = spec[kind]
    number = int if kind == "integers" else (int, float)
    if (
        not isinstance(bounds, list)
        or len(bounds) != 2
        or not all(isinstance(b, number) and not isinstance(b, bool) for b in bounds)
        or bounds[0] > bounds[1]
    ):
        raise CampaignError(f"{where}: {kind} must be [lo, hi] with lo <= hi: {bounds!r}")
    decimals = spec.get("decimals", 6)
    if kind == "integers" and "decimals" in spec:
        raise CampaignError(f"{where}: decimals apply to uniform only")
    if not isinstance(decimals, int) or not 0 <= decimals <= 12:
        raise CampaignError(f"{where}: decimals must be 0..12: {decimals!r}")
    return Sampler(name, kind, tuple(bounds), decimals)


def _axis(name: str, spec, options: set) -> Axis:
    where = f"[axes] {name}"
    flag = "--" + name.replace("_", "-")
    option = flag if flag in options else None
    if isinstance(spec, dict) and set(spec) == {"range"}:
        bounds = spec["range"]
        if (
            not isinstance(bounds, list)
            or len(bounds) != 2
            or not all(isinstance(b, int) and not isinstance(b, bool) for b in bounds)
            or bounds[0] >= bounds[1]
        ):
            raise CampaignError(f"{where}: range must be [start, stop) integers: {bounds!r}")
        items = tuple((str(v), v) for v in range(*bounds))
    elif isinstance(spec, dict):
        items = tuple((label, value) for label, value in spec.items())
    elif isinstance(spec, list):
        items = tuple((_label(v), v) for v in spec)
    else:
        raise CampaignError(
            f"{where} must be a list of values, {{range = [a, b]}} or a table of labelled values"
        )
    if not items:
        raise CampaignError(f"{where} has no value")
    for label, value in items:
        if not isinstance(value, str | int | float | bool | list):
            raise CampaignError(f"{where}: value {label!r} must be a string, number or list")
        if option is None and not all(
            isinstance(v, str) and (v == "" or v.lstrip().startswith("-")) for v in _flat(value)
        ):
            raise CampaignError(
                f"{where}: {flag} is no `exohil run` option, so its values must be option "
                f'strings such as "--plant coupled" (got {value!r})'
            )
    if len({label for label, _ in items}) != len(items):
        raise CampaignError(f"{where}: two values have the same label")
    return Axis(name, option, items)


def _label(value) -> str:
    if isinstance(value, list):
        return "+".join(text(v) for v in value) or "none"
    return text(value) if value != "" else "none"
