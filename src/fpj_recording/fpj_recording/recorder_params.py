"""Parameters of the weld recorder node: names, defaults, descriptions, ranges."""

from __future__ import annotations

from fpj_common.params import ParamSpec

PARAMS = (
    ParamSpec("output_dir", "bags", "folder receiving one bag folder per weld"),
    ParamSpec("storage", "mcap", "bag storage: mcap or sqlite3"),
    ParamSpec("include", ["/fpj/**"], "topic globs to record (* spans /)"),
    ParamSpec("exclude", [""], "topic globs not to record"),
    ParamSpec(
        "flush_interval_s",
        0.25,
        "longest time between flushes (lost on SIGKILL)",
        min=0.01,
        max=60.0,
    ),
    ParamSpec(
        "pre_roll_s",
        0.5,
        "also record messages this long (log time) before the PLUNGE status",
        min=0.0,
        max=10.0,
    ),
    ParamSpec(
        "close_delay_s",
        1.0,
        "wall time a finished weld's bag stays open for late messages of its last tick",
        min=0.0,
        max=60.0,
    ),
    ParamSpec(
        "discovery_period_s", 0.5, "wall time between topic discoveries", min=0.01, max=60.0
    ),
)
