"""``simrt study STUDY.toml``: many afap runs on Dask distributed, resumable, with a report."""

from __future__ import annotations

from pathlib import Path

from simrt.apps.cli._common import dump, number


def add_subparser(sub) -> None:
    st = sub.add_parser("study", help="a parameter study on Dask (stability map, linear "
                                      "stability, ensembles, WSP campaign): Parquet + report")
    st.add_argument("study", help="study file (config/studies/*.toml)")
    st.add_argument("--scheduler", help="an existing Dask scheduler, tcp://HOST:PORT "
                                        "(default: a local cluster on 127.0.0.1)")
    st.add_argument("--workers", type=number("", 1, integer=True), default=2,
                    help="local cluster: worker processes (default 2)")
    st.add_argument("--out", help="output folder (default out/studies/NAME)")
    st.add_argument("--retry-failed", action="store_true",
                    help="run the points whose recorded run failed again")
    st.add_argument("--check", action="store_true",
                    help="validate the study and list its points; run nothing")
    st.add_argument("--no-progress", action="store_true")
    st.add_argument("--json", action="store_true", help="print the summary as JSON")
    st.set_defaults(func=cmd_study)


def cmd_study(a) -> int:
    from simrt.studies.engine import default_out, done_records, run_study
    from simrt.studies.spec import load_study

    study = load_study(a.study)  # every point checked before any run
    if a.check:
        done = done_records(Path(a.out) if a.out else default_out(study))
        rows = [{"point": p.index, "run_id": p.run_id, "done": p.run_id in done,
                 "changes": p.changes} for p in study.points]
        dump({"study": study.cfg.name, "kind": study.cfg.kind, "points": rows})
        return 0
    res = run_study(study, a.out, scheduler=a.scheduler, workers=int(a.workers),
                    progress=not a.no_progress, retry_failed=a.retry_failed)
    if a.json:
        dump(res)
    else:
        print(f"{res['study']}: {res['points']} points, ran {res['ran']}, reused "
              f"{res['reused']}, failed {res['failed']}, {res['wall_s']:.1f} s")
        print(f"table {res['table']}")
        if "report" in res:
            print(f"report {res['report']}")
    return 0
