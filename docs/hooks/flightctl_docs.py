"""MkDocs hook: the reference pages generated from the code at build time, so they cannot drift.

A page asks for a generated block with a marker on a line of its own:

    <!-- flightctl:cli -->                 every command's --help, from flightctl.cli.build_parser
    <!-- flightctl:usage COMMAND -->       one command's usage lines, from the same parser
    <!-- flightctl:exit-codes -->          every exit code of every command (flightctl.commands)
    <!-- flightctl:keys TABLE -->          the declared keys of one spec table (KEY_TABLES)
    <!-- flightctl:scalars -->             the scalar uncertainties of a campaign spec
    <!-- flightctl:distributions -->       the keys of each distribution kind
    <!-- flightctl:gains -->               every registered controller's gains, and the loop's
    <!-- flightctl:report-metrics -->      the metrics a league can rank by
    <!-- flightctl:cost -->                the [cost] keys of a tuning file
    <!-- flightctl:checkcase-floors -->    the check cases' tolerance floor per channel
    <!-- flightctl:environment TABLE -->   the keys of [wind], [turbulence], [gusts.NAME] or
                                           [failures.NAME] (flightctl.sim.environment)

An unknown marker fails the build (a typo must not leave a page silently empty).
"""

from __future__ import annotations

import argparse
import os
import re

MARKER = re.compile(r"^<!-- flightctl:([a-z-]+)(?: ([A-Za-z0-9_.-]+))? -->$", re.M)

UNIT_SUFFIXES = (
    ("_dps", "deg/s"),
    ("_fps_per_kft", "ft/s per 1000 ft"),
    ("_pct", "percent"),
    ("_deg", "deg"),
    ("_rps", "rad/s"),
    ("_fps", "ft/s"),
    ("_ft", "ft"),
    ("_hz", "Hz"),
    ("_s", "s"),
    ("_rel", "relative (0.1 = 10 %)"),
    ("_cbar", "fraction of the mean chord"),
    ("_scale", "relative (1 = the scenario's command)"),
    ("_frac", "fraction"),
)
"""a key's unit from its name: plain numbers carry their unit in the name"""


def unit_of(name: str) -> str:
    for suffix, unit in UNIT_SUFFIXES:
        if name.endswith(suffix):
            return unit
    return "-"


def _key_tables() -> dict:
    from flightctl.campaigns import distributions, sensor_spec
    from flightctl.campaigns import spec as campaign
    from flightctl.falsify import spec as falsify
    from flightctl.league import cases as league_cases
    from flightctl.league import spec as league
    from flightctl.sim import scenario

    return {
        "scenario.loop": (scenario.LOOP_KEYS, "[scenario.loop]"),
        "scenario.requirement": (scenario.REQUIREMENT_KEYS, "[scenario.requirement]"),
        "falsify.top": (falsify.TOP_KEYS, "the tables of a falsify spec"),
        "falsify.falsify": (falsify.FALSIFY_KEYS, "[falsify]"),
        "falsify.gradient": (falsify.GRADIENT_KEYS, "[gradient]"),
        "falsify.landscape": (falsify.LANDSCAPE_KEYS, "[landscape]"),
        "campaign.top": (campaign.TOP_KEYS, "the tables of a campaign spec"),
        "campaign.campaign": (campaign.CAMPAIGN_KEYS, "[campaign]"),
        "campaign.scenario": (campaign.SCENARIO_KEYS, "[scenario]"),
        "campaign.plant": (campaign.PLANT_KEYS, "[plant]"),
        "campaign.uncertainty": (campaign.UNCERTAINTY_KEYS, "[uncertainty]"),
        "campaign.moment_factors": (
            distributions.MOMENT_FACTOR_KEYS,
            "[uncertainty.moment_factors] per-coefficient sub-tables",
        ),
        "campaign.sensors": (sensor_spec.SENSOR_KEYS, "[sensors]"),
        "campaign.failure": (campaign.FAILURE_KEYS, "[failure]"),
        "league.top": (league.TOP_KEYS, "the tables of a league spec"),
        "league.league": (league.LEAGUE_KEYS, "[league]"),
        "league.conditions": (league.CONDITION_KEYS, "[conditions]"),
        "league.controller": (league.CONTROLLER_KEYS, "[controller.LABEL]"),
        "league.report": (league.REPORT_KEYS, "[report]"),
        "league.robustness": (league_cases.CASE_KEYS, "[robustness.LABEL]"),
        "league.force_model": (league_cases.FORCE_KEYS, "[robustness.LABEL.force_model_rel]"),
    }


def _default(key) -> str:
    from flightctl.validation import show

    if key.required:
        return "required"
    if key.default is None:
        return "not set"
    return f"`{show(key.default)}`"


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def keys_markdown(table: str) -> str:
    """The table of the declared keys of ``table`` (a name of ``KEY_TABLES``)."""
    tables = _key_tables()
    if table not in tables:
        raise KeyError(f"no key table {table!r}; known: {', '.join(tables)}")
    keys, _ = tables[table]
    rows = ["| key | unit | accepted values (domain) | default |", "|---|---|---|---|"]
    for name, key in keys.items():
        rows.append(
            f"| `{name}` | {unit_of(name)} | {_cell(key.constraint.describe())} | {_default(key)} |"
        )
    return "\n".join(rows)


def scalars_markdown() -> str:
    """The scalar uncertainties of a campaign spec: nominal value, domain, meaning."""
    from flightctl.campaigns.spec import SCALARS

    rows = [
        "| key | unit | domain of its distribution | nominal | meaning |",
        "|---|---|---|---|---|",
    ]
    for name, s in SCALARS.items():
        rows.append(
            f"| `{name}` | {unit_of(name)} | {s.domain.range_text()} | {s.nominal:g} | "
            f"{_cell(s.meaning)} |"
        )
    return "\n".join(rows)


def distributions_markdown() -> str:
    """The keys of each distribution kind (besides ``distribution`` itself)."""
    from flightctl.campaigns.distributions import DISTRIBUTION_KEYS, FACTOR_KINDS, KINDS

    rows = ["| distribution | for | keys (accepted values, default) |", "|---|---|---|"]
    for kind, keys in DISTRIBUTION_KEYS.items():
        use = "every uncertainty" if kind in KINDS else "moment factors only"
        assert kind in FACTOR_KINDS
        parts = [
            f"`{n}`: {_cell(k.constraint.describe())}, default {_default(k)}"
            for n, k in keys.items()
        ]
        rows.append(f"| `{kind}` | {use} | {'; '.join(parts) or 'none'} |")
    return "\n".join(rows)


def _interval(spec) -> str:
    return spec.interval()


def gains_markdown() -> str:
    """Every registered controller's gains, then the command filter's, the autothrottle's and
    the outer loops'."""
    from flightctl.control import registry
    from flightctl.control.guidance import GuidanceGains
    from flightctl.sim.closed_loop import ClosedLoopConfig

    out = []
    for name in registry.names():
        ctrl = registry.make(name)
        specs = ctrl.gains.specs()
        defaults = ctrl.gains.as_dict()
        out.append(f"**`{name}`**: {_cell(getattr(ctrl, 'description', '') or '')}\n")
        out.append("| gain | unit | interval | default | meaning |")
        out.append("|---|---|---|---|---|")
        for g, spec in specs.items():
            out.append(
                f"| `{g}` | {spec.unit} | {_interval(spec)} | {defaults[g]:g} | {_cell(spec.doc)} |"
            )
        out.append("")
    cfg = ClosedLoopConfig()
    for prefix, part, what in (
        ("filter_", cfg.command_filter, "the command filter (every controller)"),
        ("autothrottle_", cfg.autothrottle, "the autothrottle (every controller)"),
        ("guidance_", GuidanceGains(), "the outer loops (a scenario with `loops`)"),
    ):
        out.append(f"**{what}**\n")
        out.append("| gain | unit | interval | default | meaning |")
        out.append("|---|---|---|---|---|")
        values = {k: getattr(part, k) for k in part.specs()}
        for g, spec in part.specs().items():
            out.append(
                f"| `{prefix}{g}` | {spec.unit} | {_interval(spec)} | {values[g]:g} | "
                f"{_cell(spec.doc)} |"
            )
        out.append("")
    return "\n".join(out)


def cost_markdown() -> str:
    """The [cost] keys of a tuning file: the fields of ``CostWeights`` with their docstrings."""
    from dataclasses import fields

    import griffe

    from flightctl.sim.sensitivity import CostWeights

    cls = griffe.load("flightctl.sim.sensitivity", resolve_aliases=False)["CostWeights"]
    rows = ["| key | default | meaning (unit) |", "|---|---|---|"]
    for f in fields(CostWeights):
        doc = cls.members[f.name].docstring
        rows.append(f"| `{f.name}` | `{f.default}` | {_cell(doc.value if doc else '')} |")
    return "\n".join(rows)


def environment_tables() -> dict:
    """table -> (structure keys, numbers) of ``flightctl.sim.environment``."""
    from flightctl.sim import environment as env

    return {
        "wind": (env.WIND_KEYS, env.WIND_QUANTITIES),
        "turbulence": (env.TURBULENCE_KEYS, env.TURBULENCE_QUANTITIES),
        "gusts": (env.GUST_KEYS, env.GUST_QUANTITIES),
        "failures": (env.FAILURE_KEYS, env.FAILURE_QUANTITIES),
    }


def environment_markdown(table: str) -> str:
    """The keys of an environment table: its structure, then its numbers (each fixed, or in a
    campaign or league spec a distribution inside the domain)."""
    from flightctl.validation import MISSING

    tables = environment_tables()
    if table not in tables:
        raise KeyError(f"no environment table {table!r}; known: {', '.join(tables)}")
    keys, numbers = tables[table]
    rows = [
        "| key | unit | accepted values (domain) | default | meaning |",
        "|---|---|---|---|---|",
    ]
    for name, key in keys.items():
        rows.append(
            f"| `{name}` | - | {_cell(key.constraint.describe())} | {_default(key)} | structure |"
        )
    for name, q in numbers.items():
        default = "required" if q.default is MISSING else (
            "not set" if q.default is None else f"`{q.default:g}`")  # fmt: skip
        rows.append(
            f"| `{name}` | {unit_of(name)} | a number in {q.domain.range_text()} (or a "
            f"distribution) | {default} | {_cell(q.meaning)} |"
        )
    return "\n".join(rows)


def report_metrics_markdown() -> str:
    from flightctl.league.spec import REPORT_METRICS

    return "\n".join(f"- `{m}`" for m in REPORT_METRICS)


def _parsers(parser: argparse.ArgumentParser, prefix: str):
    yield prefix, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _parsers(sub, f"{prefix} {name}")


def cli_markdown() -> str:
    """``--help`` of ``flightctl`` and of every (sub)command, as the parser prints it."""
    from flightctl.cli import build_parser

    old = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "100"  # argparse wraps at $COLUMNS; keep the page stable
    try:
        parser = build_parser()
        out = []
        for name, p in _parsers(parser, "flightctl"):
            level = "##" if name.count(" ") <= 1 else "###"
            out.append(f"{level} `{name}`\n\n```text\n{p.format_help().rstrip()}\n```\n")
        return "\n".join(out)
    finally:
        if old is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = old


def usage_markdown(command: str) -> str:
    """The usage lines of ``flightctl COMMAND`` as its parser prints them."""
    from flightctl.cli import build_parser

    old = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "100"
    try:
        for name, p in _parsers(build_parser(), "flightctl"):
            if name == f"flightctl {command}":
                return f"```text\n{p.format_usage().rstrip()}\n```"
        raise ValueError(f"flightctl:usage: no command {command!r}")
    finally:
        if old is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = old


def exit_codes_markdown() -> str:
    """Every exit code of every command, in one table (``flightctl.commands.EXIT_CODES`` and
    ``COMMAND_EXITS``)."""
    from flightctl.commands import COMMAND_EXITS, COMMANDS, EXIT_CODES

    codes = list(EXIT_CODES)
    rows = [
        "| code | meaning (every command) |",
        "|---|---|",
        *(f"| {c} | {_cell(m)} |" for c, m in EXIT_CODES.items()),
        "",
        "| command | " + " | ".join(f"`{c}`" for c in codes) + " |",
        "|---|" + "---|" * len(codes),
    ]
    grouped = {c.split(" ")[0] for c in COMMAND_EXITS if " " in c}  # campaign: its subcommands
    commands = sorted({*COMMANDS, *COMMAND_EXITS} - (grouped - set(COMMAND_EXITS)))
    usual = {"0": "done", "1": "failed", "2": "bad input", "128+N": "stopped"}
    for name in commands:
        own = COMMAND_EXITS.get(name, {})
        cells = []
        for c in codes:
            cells.append(_cell(own[c]) if c in own else usual.get(c, "-"))
        rows.append(f"| `flightctl {name}` | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def generate(kind: str, arg: str | None) -> str:
    if kind == "cli":
        return cli_markdown()
    if kind == "usage" and arg:
        return usage_markdown(arg)
    if kind == "exit-codes":
        return exit_codes_markdown()
    if kind == "keys" and arg:
        return keys_markdown(arg)
    if kind == "scalars":
        return scalars_markdown()
    if kind == "distributions":
        return distributions_markdown()
    if kind == "gains":
        return gains_markdown()
    if kind == "cost":
        return cost_markdown()
    if kind == "report-metrics":
        return report_metrics_markdown()
    if kind == "checkcase-floors":
        from flightctl.metrics.checkcase import tolerance_text

        return tolerance_text()
    if kind == "environment" and arg:
        return environment_markdown(arg)
    raise ValueError(f"unknown flightctl docs marker {kind!r} {arg or ''}")


def expand(markdown: str) -> str:
    return MARKER.sub(lambda m: generate(m.group(1), m.group(2)), markdown)


def on_page_markdown(markdown, page, config, files):  # mkdocs hook
    return expand(markdown)


__all__ = [
    "cli_markdown",
    "environment_markdown",
    "expand",
    "gains_markdown",
    "keys_markdown",
    "unit_of",
]
