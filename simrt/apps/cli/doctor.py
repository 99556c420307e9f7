"""``simrt doctor``: the host's readiness for a core layout."""

from __future__ import annotations


def add_subparser(sub) -> None:
    dr = sub.add_parser("doctor", help="the host's readiness for a core layout (RT kernel, "
                                       "isolated cores, limits); exit 1 on blockers")
    dr.add_argument("--layout", help="config/rt/NAME.toml or a file")
    dr.add_argument("--json", action="store_true")
    dr.set_defaults(func=cmd_doctor)


def cmd_doctor(a) -> int:
    from simrt.runtime import doctor
    from simrt.runtime.workers import cpus, host_layout, layout_path, load_layout, oversubscribed

    auto = doctor.Check("auto layout", host_layout(), True, False,
                        'what a rig config\'s layout = "auto" runs here (a core left for the '
                        'bridges, the ECUs and the recorder)')
    if a.layout:
        lay = load_layout(layout_path(a.layout), host=False)
        need = 1 + len(lay.workers)
        why = oversubscribed(lay)
        wait = doctor.Check("wait", f"{lay.wait}" + (" -> yield" if why else ""), why is None,
                            False, why or "")
        return doctor.main(cpus(lay) or None, need, as_json=a.json, extra=[auto, wait])
    return doctor.main(None, None, as_json=a.json, extra=[auto])
