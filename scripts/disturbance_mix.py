r"""Which mix of friction and advection variation fits the paper's σ_TF best (docs/sim.md).

Takes three paper-profile campaigns of the same rows and seed (``fpj-campaign --profiles
paper``): one with the process disturbances off, one with only the friction variation and one
with only the advection variation at known amplitudes. σ_TF² of a row is taken as the sum of
the disturbance-free σ² (sensor noise, settling in the window) and one term per disturbance
that scales with its amplitude squared, so the three runs predict σ_TF for any mix. Per
material this prints the mix with the smallest log-RMS of simulated / paper σ_TF and, for it,
the rows within the acceptance factor (1.5 on Table 4, 2 on Tables 5-6). A prediction only:
the mix it names must be run (``fpj-campaign``) before anything is claimed about it.

    python scripts/disturbance_mix.py OFF.csv FRICTION.csv ADVECTION.csv \
        --friction pehd_6082=0.168 --friction pa6gf30_6082=0.25 --friction ppscf_2024=0.25 \
        --advection 0.22
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

import numpy as np

from fpj_studies.campaign import sigma_tf_within

Key = tuple[str, float, float]


def _sigmas(path: Path) -> dict[Key, tuple[float, float, str]]:
    """(material, v, T_set) -> (simulated σ_TF, paper σ_TF, table) of the paper profile."""
    out: dict[Key, tuple[float, float, str]] = {}
    with path.open(newline="") as f:
        for r in csv.DictReader(f):
            if r["profile"] == "paper":
                key = (
                    r["material"],
                    float(r["feed_rate_mm_min"]),
                    float(r["temperature_setpoint_c"]),
                )
                out[key] = (float(r["sigma_tf_c"]), float(r["paper_sigma_tf_c"]), r["table"])
    return out


def _within(sim: list[float], keys: list[Key], off: dict[Key, tuple[float, float, str]]) -> int:
    """Rows whose σ_TF is within the campaign's acceptance factor of the paper's."""
    return sum(sigma_tf_within(s, off[k][1], off[k][2]) for s, k in zip(sim, keys, strict=True))


def _log_rms(sim: list[float], keys: list[Key], off: dict[Key, tuple[float, float, str]]) -> float:
    """RMS of log(simulated / paper σ_TF)."""
    return math.sqrt(
        sum(math.log(s / off[k][1]) ** 2 for s, k in zip(sim, keys, strict=True)) / len(keys)
    )


def _amplitude(text: str) -> tuple[str, float]:
    name, _, value = text.partition("=")
    try:
        return name, float(value)
    except ValueError:
        msg = f"expected MATERIAL=AMPLITUDE, got {text!r}"
        raise argparse.ArgumentTypeError(msg) from None


def main(argv: list[str] | None = None) -> int:
    """Print the best mix per material; 2 on bad input."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("off_csv", type=Path, help="campaign.csv with the disturbances off")
    parser.add_argument("friction_csv", type=Path, help="campaign.csv with only the friction one")
    parser.add_argument(
        "advection_csv", type=Path, help="campaign.csv with only the advection one"
    )
    parser.add_argument(
        "--friction",
        dest="fric",
        type=_amplitude,
        action="append",
        default=[],
        help="MATERIAL=amplitude of that run",
    )
    parser.add_argument("--advection", type=float, required=True, help="amplitude of that run")
    parser.add_argument("--friction-cap", type=float, default=0.25)
    parser.add_argument("--advection-cap", type=float, default=0.6)
    args = parser.parse_args(argv)
    try:
        off, fric, adv = (
            _sigmas(p) for p in (args.off_csv, args.friction_csv, args.advection_csv)
        )
    except (OSError, KeyError, ValueError) as exc:
        print(f"disturbance_mix: cannot read the campaigns: {exc}", file=sys.stderr)
        return 2
    f0 = dict(args.fric)
    for material in sorted({k[0] for k in off}):
        keys = [k for k in off if k[0] == material and k in fric and k in adv]
        if material not in f0 or not keys:
            print(f"{material}: skipped (no friction amplitude or no common rows)")
            continue
        best: tuple[float, float, float, list[float]] | None = None
        for a in np.linspace(0.0, args.friction_cap, 51):
            for b in np.linspace(0.0, args.advection_cap, 61):
                predicted = []
                for k in keys:
                    base = off[k][0]
                    fx = max(fric[k][0] ** 2 - base**2, 0.0)
                    ax = max(adv[k][0] ** 2 - base**2, 0.0)
                    predicted.append(
                        math.sqrt(
                            base**2 + (a / f0[material]) ** 2 * fx + (b / args.advection) ** 2 * ax
                        )
                    )
                err = sum(
                    math.log(s / off[k][1]) ** 2 for s, k in zip(predicted, keys, strict=True)
                )
                if best is None or err < best[0]:
                    best = (err, float(a), float(b), predicted)
        assert best is not None
        err, a, b, predicted = best
        within = _within(predicted, keys, off)
        rms = math.sqrt(err / len(keys))
        measured = [fric[k][0] for k in keys]
        print(
            f"{material}: as measured with the friction variation alone: log-RMS "
            f"{_log_rms(measured, keys, off):.3f}, {_within(measured, keys, off)} of {len(keys)}"
        )
        print(
            f"{material}: friction {a:.3f}, advection {b:.3f}: log-RMS {rms:.3f}, "
            f"{within} of {len(keys)} rows within the factor"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
