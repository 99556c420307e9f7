"""``simrt benchmark``: public benchmarks in their reference's conventions."""

from __future__ import annotations

from simrt.apps.cli._common import dump
from simrt.config import MBENCH
from simrt.core import fields as F


def add_subparser(sub) -> None:
    b = sub.add_parser("benchmark", help="public benchmarks in their reference's conventions")
    b.add_argument("name", choices=["manchester-contact"])
    b.add_argument("--law", default="fastsim", choices=["fastsim", "kalker-she", "polach"])
    b.add_argument("--contact-model", default="hertz", choices=F.choices(F.LAW_FIELDS, "model"),
                   help="normal contact: Hertz per patch, or ANALYN / KPEC on 0.2 mm strips")
    b.add_argument("--config", default=str(MBENCH))
    b.add_argument("--json", action="store_true")
    b.add_argument("--plot")
    b.set_defaults(func=cmd_benchmark)


def cmd_benchmark(a) -> int:
    from simrt.validate import manchester as benchmarks
    from simrt.wheelrail.pair_cfg import load_wheelrail

    wr, _ = load_wheelrail(a.config)
    rows = benchmarks.manchester_contact(wr, a.law, contact_model=a.contact_model)
    if a.plot:
        from simrt.apps.plots import a22_plot

        a22_plot(a.plot, rows)
    if a.json:
        dump(rows)
    else:
        from simrt.apps.report import print_a22

        print_a22(rows)
    return 0
