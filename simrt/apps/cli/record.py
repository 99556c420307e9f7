"""``simrt record check``: what a recording holds and what was lost."""

from __future__ import annotations

from simrt.apps.cli._common import UsageError, number, show


def add_subparser(sub) -> None:
    rc = sub.add_parser("record", help="recordings (MCAP)")
    rcs = rc.add_subparsers(dest="record_cmd", required=True)
    rck = rcs.add_parser("check", help="what a recording holds and what was lost; exit 1 "
                                       "unless complete with every hash right")
    rck.add_argument("file")
    rck.add_argument("--json", action="store_true")
    rck.set_defaults(func=cmd_record)
    rsc = rcs.add_parser("scene", help="IN re-run (as replay does) with the live view's "
                                       "Foxglove scene added: /simrt/scene, /simrt/tf -> OUT")
    rsc.add_argument("input")
    rsc.add_argument("output")
    rsc.add_argument("--hz", type=number("Hz", 0.1, 1000), default=10.0,
                     help="scene frames per simulated second (default 10)")
    rsc.add_argument("--exaggerate", type=number("", 1, 1000), default=20.0,
                     help="lateral displacement, roll and yaw drawn this many times (20)")
    rsc.add_argument("--json", action="store_true")
    rsc.set_defaults(func=cmd_scene)


def cmd_record(a) -> int:
    from simrt.record.check import check, render

    rep = check(a.file)  # a missing or damaged file: a report that says so, exit 1
    show(a, rep, render)
    return 0 if rep["ok"] else 1


def cmd_scene(a) -> int:
    from simrt.record.reader import RecordingError
    from simrt.record.scene import SceneError, add_scene
    from simrt.view.scene import Look

    try:
        rep = add_scene(a.input, a.output, a.hz, Look(exaggerate=a.exaggerate))
    except (SceneError, RecordingError) as e:
        raise UsageError(str(e)) from None
    show(a, rep, lambda r: (f"{r['output']}: {r['scene_frames']} scene frames at {r['hz']:g} "
                            f"Hz added to the {r['copied_messages']} messages of {r['input']}"))
    return 0
