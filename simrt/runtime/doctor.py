"""Host readiness for a core layout: kernel, isolation, limits, governor, SMT, cores.

Every check reads files under ``root`` (``root/proc/...``, ``root/sys/...``), so tests can
point it at a fake tree. A missing file gives value ``"unknown"`` (not ok, not a blocker).
Only a host that cannot hold the layout at all (too few CPUs, layout CPUs absent or outside
the process's cpuset) is a blocker; the rest degrades jitter and comes with advice.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import asdict, dataclass
from pathlib import Path

from rich.console import Console
from rich.table import Table

from simrt.runtime import stale

MEMLOCK_MIN = 256 * 2**20  # bytes
CAP_SYS_NICE = 23  # bit in /proc/self/status CapEff
_DOC = "see systemd/README.md"
_RANGE = re.compile(r"^(\d+)(?:-(\d+)(?::(\d+)/(\d+))?)?$")


@dataclass
class Check:
    """One row of the report; ``blocker`` means the layout cannot run on this host."""

    name: str
    value: str
    ok: bool
    blocker: bool
    advice: str


def parse_cpu_list(text: str) -> list[int]:
    """Kernel cpu-list syntax (``"0-3,5,8-15:2/4"``) -> sorted CPU numbers.

    Tokens without digits (isolcpus flags such as ``managed_irq``, ``domain``; ``(null)``) are
    dropped; a token with digits that is not a CPU or range raises ``ValueError``.
    """
    cpus: set[int] = set()
    for tok in text.strip().split(","):
        tok = tok.strip()
        if not any(c.isdigit() for c in tok):
            continue
        m = _RANGE.match(tok)
        if not m:
            raise ValueError(f"malformed CPU list {text!r}: bad token {tok!r}")
        a = int(m[1])
        b = int(m[2]) if m[2] else a
        used, group = (int(m[3]), int(m[4])) if m[3] else (1, 1)
        if b < a or not 0 < used <= group:
            raise ValueError(f"malformed CPU list {text!r}: bad range {tok!r}")
        cpus.update(c for c in range(a, b + 1) if (c - a) % group < used)
    return sorted(cpus)


def format_cpu_list(cpus) -> str:
    """Inverse of :func:`parse_cpu_list` (ranges compressed); ``"-"`` when empty."""
    cs = sorted(set(cpus))
    parts, i = [], 0
    while i < len(cs):
        j = i
        while j + 1 < len(cs) and cs[j + 1] == cs[j] + 1:
            j += 1
        parts.append(str(cs[i]) if i == j else f"{cs[i]}-{cs[j]}")
        i = j + 1
    return ",".join(parts) or "-"


def _read(root: Path, rel: str) -> str | None:
    try:
        return (root / rel).read_text().strip()
    except (OSError, UnicodeDecodeError):
        return None


def _unknown(name: str, advice: str) -> Check:
    return Check(name, "unknown", False, False, advice)


def _limit(limits: str | None, label: str) -> tuple[str, str] | None:
    """(soft, hard) of one ``/proc/<pid>/limits`` row."""
    m = re.search(rf"^{label}\s+(\S+)\s+(\S+)", limits or "", re.M)
    return (m[1], m[2]) if m else None


def _status_field(status: str | None, key: str) -> str | None:
    m = re.search(rf"^{key}:\s*(\S+)", status or "", re.M)
    return m[1] if m else None


def _preempt(root: Path, live: bool) -> Check:
    name, advice = "kernel preemption", (
        "PREEMPT_RT kernel recommended for hard real time (stock kernels: wake-up latency "
        "spikes of 100 µs and more)")
    if _read(root, "sys/kernel/realtime") == "1":
        return Check(name, "PREEMPT_RT", True, False, "")
    version = _read(root, "proc/version") or (os.uname().version if live else None)
    if version is None:
        return _unknown(name, "cannot read /proc/version; " + advice)
    if re.search(r"\bPREEMPT_RT\b", version):
        return Check(name, "PREEMPT_RT", True, False, "")
    model = ("PREEMPT_DYNAMIC" if "PREEMPT_DYNAMIC" in version
             else "PREEMPT" if re.search(r"\bPREEMPT\b", version) else "none/voluntary")
    mode = re.search(r"\((\w+)\)", _read(root, "sys/kernel/debug/sched/preempt") or "")
    if mode:
        model += f" ({mode[1]})"
    return Check(name, model, False, False, advice)


def _isolation(root: Path, cmdline: str | None, layout: list[int] | None,
               online: list[int] | None) -> list[Check]:
    out = []
    params = {"isolcpus": "sys/devices/system/cpu/isolated",
              "nohz_full": "sys/devices/system/cpu/nohz_full", "rcu_nocbs": None}
    for param, sysfile in params.items():
        raw = re.findall(rf"(?:^|\s){param}=(\S+)", cmdline or "")
        extra = _read(root, sysfile) if sysfile else None
        if cmdline is None and extra is None:
            out.append(_unknown(param, f"cannot read /proc/cmdline; add {param}= for the "
                                       "layout's RT CPUs"))
            continue
        try:
            cpus = set(parse_cpu_list(extra or ""))
            for r in raw:
                cpus |= set(online or []) if "all" in r.split(",") else set(parse_cpu_list(r))
        except ValueError as e:
            out.append(Check(param, f"unparseable: {e}", False, False, "fix the kernel cmdline"))
            continue
        value = format_cpu_list(cpus) if cpus else "none"
        if layout:
            miss = sorted(set(layout) - cpus)
            ok = not miss
            value += " (layout covered)" if ok else f" (layout {format_cpu_list(miss)} not covered)"
            advice = "" if ok else f"add {param}={format_cpu_list(layout)} to the kernel cmdline"
        else:
            ok = bool(cpus)
            advice = "" if ok else f"add {param}=<RT CPUs> to the kernel cmdline"
        out.append(Check(param, value, ok, False, advice))
    return out


def _rt_runtime(root: Path) -> Check:
    name = "sched_rt_runtime_us"
    v = _read(root, "proc/sys/kernel/sched_rt_runtime_us")
    if v is None:
        return _unknown(name, "cannot read it; set kernel.sched_rt_runtime_us=-1")
    return Check(name, v, v == "-1", False, "" if v == "-1" else (
        "sysctl kernel.sched_rt_runtime_us=-1 (the default 950000 throttles RT tasks for "
        "50 ms of every second)"))


def _memlock(limits: str | None) -> Check:
    name = "memlock limit"
    lim = _limit(limits, "Max locked memory")
    if lim is None:
        return _unknown(name, "cannot read proc/self/limits; set LimitMEMLOCK=infinity")
    soft, hard = lim
    ok = soft == "unlimited" or (soft.isdigit() and int(soft) >= MEMLOCK_MIN)
    show = "unlimited" if soft == "unlimited" else (
        f"{int(soft) / 2**20:g} MiB" if soft.isdigit() else soft)
    return Check(name, show, ok, False, "" if ok else (
        f"need unlimited or >= {MEMLOCK_MIN // 2**20} MiB for mlockall: LimitMEMLOCK=infinity "
        f"or `ulimit -l unlimited` (hard limit {hard}), {_DOC}"))


def _rtprio(limits: str | None, status: str | None, live: bool) -> Check:
    name = "rtprio limit"
    lim = _limit(limits, "Max realtime priority")
    cap = _status_field(status, "CapEff")
    has_cap = cap is not None and re.fullmatch(r"[0-9a-fA-F]+", cap) is not None \
        and bool(int(cap, 16) >> CAP_SYS_NICE & 1)
    root_user = live and cap is None and os.geteuid() == 0  # CapEff, when known, decides
    if lim is None and not (has_cap or root_user):
        return _unknown(name, "cannot read proc/self/limits; set LimitRTPRIO=99")
    soft = lim[0] if lim else "?"
    ok = (soft.isdigit() and int(soft) > 0) or soft == "unlimited" or has_cap or root_user
    value = soft + (" (CAP_SYS_NICE)" if has_cap else "") + (" (root)" if root_user else "")
    return Check(name, value, ok, False, "" if ok else (
        f"SCHED_FIFO will be refused: LimitRTPRIO=99 or CAP_SYS_NICE, {_DOC}"))


def _governor(root: Path, cpus: list[int]) -> Check:
    name = "cpu governor"
    govs = {c: _read(root, f"sys/devices/system/cpu/cpu{c}/cpufreq/scaling_governor")
            for c in cpus}
    if not govs or all(g is None for g in govs.values()):
        return _unknown(name, "no cpufreq (VM or fixed clock?): check BIOS/hypervisor power "
                              "settings")
    kinds = {g or "unknown" for g in govs.values()}
    value = kinds.pop() if len(kinds) == 1 else ", ".join(
        f"cpu{c}={g or 'unknown'}" for c, g in govs.items())
    ok = all(g == "performance" for g in govs.values())
    return Check(name, value, ok, False, "" if ok else (
        "set the performance governor on the layout's CPUs (cpupower frequency-set -g "
        "performance)"))


def _smt(root: Path) -> Check:
    v = _read(root, "sys/devices/system/cpu/smt/active")
    if v is None:
        return _unknown("SMT", "cannot read smt/active; keep the RT CPUs' siblings idle")
    on = v == "1"
    return Check("SMT", "on" if on else "off", not on, False, (
        "disable SMT (nosmt / smt/control) or keep the RT CPUs' siblings idle") if on else "")


def _cores(online: list[int] | None, layout: list[int] | None, needed: int | None) -> Check:
    name = "core count"
    if online is None:
        return _unknown(name, "cannot read sys/devices/system/cpu/online")
    value = f"{len(online)} online ({format_cpu_list(online)})"
    problems = []
    if needed is not None:
        value += f"; layout needs {needed}"
        if len(online) < needed:
            problems.append(f"{needed} CPUs needed, {len(online)} online")
    absent = sorted(set(layout or []) - set(online))
    if absent:
        problems.append(f"layout CPUs {format_cpu_list(absent)} do not exist / are offline")
    return Check(name, value, not problems, bool(problems),
                 "; ".join(problems) + (": use a layout for this host" if problems else ""))


def _stale(root: Path) -> Check:
    """Segments in /dev/shm that killed runs left (``stale.find``)."""
    if not (root / "dev" / "shm").is_dir():
        return _unknown("stale segments", "no /dev/shm: POSIX shared memory is needed")
    segs = stale.find(str(root / "dev" / "shm"), root / "proc")
    if not segs:
        return Check("stale segments", "none", True, False, "")
    mb = sum(s["bytes"] for s in segs) / 2**20
    names = ", ".join(s["name"] for s in segs[:3]) + (" ..." if len(segs) > 3 else "")
    return Check("stale segments", f"{len(segs)} ({mb:.1f} MB): {names}", False, False,
                 "left by runs killed whole; the supervisor removes them when it starts")


def cpuset_path(root: Path) -> str | None:
    """The cgroup-v2 cpuset.cpus.effective of this process, relative to root (or None).

    The cpuset, not the affinity mask, bounds where the loop may pin itself: a unit's
    CPUAffinity= only sets the mask its processes start with.
    """
    cg = _read(root, "proc/self/cgroup")
    for line in (cg or "").splitlines():
        if line.startswith("0::"):
            rel = f"sys/fs/cgroup{line[3:].rstrip('/')}/cpuset.cpus.effective"
            if _read(root, rel):
                return rel
    return "sys/fs/cgroup/cpuset.cpus.effective" if _read(
        root, "sys/fs/cgroup/cpuset.cpus.effective") else None


def _affinity(status: str | None, layout: list[int] | None, needed: int | None,
              online: list[int] | None, root: Path = Path("/")) -> Check:
    name = "cpu affinity"
    rel = cpuset_path(root)
    raw = _read(root, rel).strip() if rel else _status_field(status, "Cpus_allowed_list")
    if raw is None:
        return _unknown(name, "cannot read the cpuset or Cpus_allowed_list")
    try:
        allowed = parse_cpu_list(raw)
    except ValueError as e:
        return Check(name, f"unparseable: {e}", False, False, "")
    # absent CPUs are the core-count row's blocker; here only those the cpuset excludes
    outside = sorted(c for c in set(layout or [])
                     if c not in allowed and (online is None or c in online))
    short = needed is not None and len(allowed) < needed
    bad = bool(outside) or short
    advice = ""
    if bad:
        advice = (f"layout CPUs {format_cpu_list(outside)} outside this process's cpuset"
                  if outside else f"only {len(allowed)} CPUs allowed, {needed} needed")
        advice += "; widen the cpuset (AllowedCPUs=, docker --cpuset-cpus)"
    return Check(name, f"allowed {format_cpu_list(allowed)}", not bad, bad, advice)


def check(layout_cpus: list[int] | None = None, n_cpus_needed: int | None = None,
          root: Path = Path("/")) -> list[Check]:
    """Run every check for a layout (its CPUs and/or how many it needs) on the host ``root``."""
    root = Path(root)
    live = root.resolve() == Path("/")
    if n_cpus_needed is None and layout_cpus:
        n_cpus_needed = len(set(layout_cpus))
    online_raw = _read(root, "sys/devices/system/cpu/online")
    try:
        online = parse_cpu_list(online_raw) if online_raw is not None else None
    except ValueError:
        online = None
    limits = _read(root, "proc/self/limits")
    status = _read(root, "proc/self/status")
    cmdline = _read(root, "proc/cmdline")
    gov_cpus = sorted(set(layout_cpus or online or []))
    return [
        _preempt(root, live),
        *_isolation(root, cmdline, layout_cpus, online),
        _rt_runtime(root),
        _memlock(limits),
        _rtprio(limits, status, live),
        _governor(root, gov_cpus),
        _smt(root),
        _cores(online, layout_cpus, n_cpus_needed),
        _affinity(status, layout_cpus, n_cpus_needed, online, root),
        _stale(root),
    ]


def blockers(checks: list[Check]) -> list[Check]:
    """The checks that stop the layout from running here."""
    return [c for c in checks if c.blocker]


def render(checks: list[Check]) -> Table:
    """A rich table: check, value, status (ok / warn / BLOCKER), advice."""
    t = Table(title="simrt doctor")
    for col in ("check", "value", "status", "advice"):
        t.add_column(col, overflow="fold")
    for c in checks:
        st = ("[bold red]BLOCKER[/]" if c.blocker else "[green]ok[/]" if c.ok
              else "[yellow]warn[/]")
        t.add_row(c.name, c.value, st, c.advice)
    return t


def to_json(checks: list[Check]) -> list[dict]:
    """Plain dicts, one per check (for ``--json``)."""
    return [asdict(c) for c in checks]


def main(layout_cpus: list[int] | None = None, n_cpus_needed: int | None = None,
         as_json: bool = False, root: Path = Path("/"), extra: list[Check] = ()) -> int:
    """Print the report (table or JSON) with the ``extra`` findings; exit code 1 if any
    blocker, else 0."""
    checks = check(layout_cpus, n_cpus_needed, root) + list(extra)
    bad = blockers(checks)
    if as_json:
        print(json.dumps(to_json(checks), indent=2))
    else:
        con = Console()
        con.print(render(checks))
        con.print(f"[bold red]{len(bad)} blocker(s)[/]" if bad else "[green]no blockers[/]")
    return 1 if bad else 0
