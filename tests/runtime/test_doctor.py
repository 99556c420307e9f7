"""Host readiness checks against fake /proc and /sys trees, and once against the real host."""

import json
from pathlib import Path

import pytest
from rich.table import Table

from simrt.runtime import doctor

LIMITS = """\
Limit                     Soft Limit           Hard Limit           Units     
Max cpu time              unlimited            unlimited            seconds   
Max file size             unlimited            unlimited            bytes     
Max stack size            8388608              unlimited            bytes     
Max locked memory         {memlock:<20} {memlock:<20} bytes     
Max nice priority         0                    0                    
Max realtime priority     {rtprio:<20} {rtprio:<20} 
Max realtime timeout      unlimited            unlimited            us        
"""  # noqa: W291 (the kernel pads rows with spaces)


def make_tree(root: Path, *, n_cpus=8, memlock="unlimited", rtprio="99", rt="1",
              version="Linux version 6.6.30-rt30 #1 SMP PREEMPT_RT", smt="0",
              cmdline="BOOT_IMAGE=/vmlinuz isolcpus=2-7 nohz_full=2-7 rcu_nocbs=2-7",
              governor="performance", rt_runtime="-1", capeff="0000000000000000") -> Path:
    cpu = f"0-{n_cpus - 1}"
    files = {
        "proc/version": version,
        "proc/cmdline": cmdline,
        "proc/sys/kernel/sched_rt_runtime_us": rt_runtime,
        "proc/self/limits": LIMITS.format(memlock=memlock, rtprio=rtprio),
        "proc/self/status": f"Name:\tpython\nCapEff:\t{capeff}\nCpus_allowed_list:\t{cpu}\n",
        "sys/kernel/realtime": rt,
        "sys/devices/system/cpu/online": cpu,
        "sys/devices/system/cpu/smt/active": smt,
    }
    for c in range(n_cpus):
        files[f"sys/devices/system/cpu/cpu{c}/cpufreq/scaling_governor"] = governor
    for rel, text in files.items():
        if text is None:
            continue
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text + "\n")
    (root / "dev" / "shm").mkdir(parents=True, exist_ok=True)  # no stale segments
    return root


def by_name(checks):
    return {c.name: c for c in checks}


def test_ready_host_all_ok(tmp_path):
    root = make_tree(tmp_path)
    checks = doctor.check([2, 3, 4, 5], root=root)
    bad = [c for c in checks if not c.ok]
    assert not bad, bad
    assert doctor.blockers(checks) == []
    c = by_name(checks)
    assert c["kernel preemption"].value == "PREEMPT_RT"
    assert c["isolcpus"].value.startswith("2-7")
    assert c["memlock limit"].value == "unlimited"
    assert c["rtprio limit"].value == "99"
    assert c["cpu governor"].value == "performance"
    assert c["core count"].value.startswith("8 online (0-7)")
    assert doctor.main([2, 3, 4, 5], as_json=True, root=root) == 0


def test_small_host_blocks_big_layout(tmp_path, capsys):
    root = make_tree(tmp_path, n_cpus=2)
    checks = doctor.check(list(range(8)), 8, root=root)
    b = by_name(doctor.blockers(checks))
    assert "core count" in b and not b["core count"].ok
    assert "8 CPUs needed, 2 online" in b["core count"].advice
    assert "2-7" in b["core count"].advice  # layout CPUs that do not exist
    assert doctor.main(list(range(8)), 8, root=root) == 1
    out = capsys.readouterr().out
    assert "BLOCKER" in out and "blocker" in out
    # only a count needed, no CPU list: still a blocker
    assert doctor.blockers(doctor.check(None, 4, root=root))


def test_stock_host_warns_without_blocking(tmp_path):
    root = make_tree(tmp_path, n_cpus=4, rt="0", version="Linux version 6.8.0 #1 SMP "
                     "PREEMPT_DYNAMIC", cmdline="quiet isolcpus=managed_irq,domain,3",
                     memlock="8388608", rtprio="0", governor="powersave", smt="1",
                     rt_runtime="950000")
    checks = doctor.check([2, 3], root=root)
    assert doctor.blockers(checks) == []
    c = by_name(checks)
    for name in ("kernel preemption", "isolcpus", "nohz_full", "rcu_nocbs",
                 "sched_rt_runtime_us", "memlock limit", "rtprio limit", "cpu governor", "SMT"):
        assert not c[name].ok and c[name].advice, name
    assert c["kernel preemption"].value == "PREEMPT_DYNAMIC"
    assert "2 not covered" in c["isolcpus"].value
    assert c["memlock limit"].value == "8 MiB"
    assert "950000" in c["sched_rt_runtime_us"].advice
    assert c["core count"].ok and c["cpu affinity"].ok
    # CAP_SYS_NICE (bit 23) makes a zero rtprio limit fine
    root2 = make_tree(tmp_path / "cap", rtprio="0", capeff="0000000000800000")
    assert by_name(doctor.check(root=root2))["rtprio limit"].ok


def test_missing_files_unknown(tmp_path):
    (tmp_path / "proc").mkdir()
    checks = doctor.check([0], root=tmp_path)
    assert all(c.value == "unknown" and not c.ok and not c.blocker for c in checks), checks
    assert all(c.advice for c in checks)
    assert doctor.main([0], root=tmp_path) == 0


def test_render_and_json(tmp_path):
    checks = doctor.check(root=make_tree(tmp_path))
    t = doctor.render(checks)
    assert isinstance(t, Table) and t.row_count == len(checks)
    js = doctor.to_json(checks)
    assert json.loads(json.dumps(js)) == js
    assert set(js[0]) == {"name", "value", "ok", "blocker", "advice"}


@pytest.mark.parametrize("text, cpus", [
    ("", []),
    ("0", [0]),
    ("0-3,5,7-8", [0, 1, 2, 3, 5, 7, 8]),
    ("managed_irq,domain,2-3", [2, 3]),
    (" 3,1,1-2\n", [1, 2, 3]),
    ("(null)", []),
    ("0-7:2/4", [0, 1, 4, 5]),
])
def test_parse_cpu_list(text, cpus):
    assert doctor.parse_cpu_list(text) == cpus


@pytest.mark.parametrize("text", ["3-1", "1-", "-2", "1-2-3", "x1", "1,2a", "0-7:5/4"])
def test_parse_cpu_list_malformed(text):
    with pytest.raises(ValueError, match="malformed CPU list"):
        doctor.parse_cpu_list(text)


def test_format_cpu_list_roundtrip():
    cpus = [0, 1, 2, 3, 5, 7, 8]
    assert doctor.format_cpu_list(cpus) == "0-3,5,7-8"
    assert doctor.parse_cpu_list(doctor.format_cpu_list(cpus)) == cpus
    assert doctor.format_cpu_list([]) == "-"


def test_real_host():
    checks = doctor.check()
    c = by_name(checks)
    assert "core count" in c and c["core count"].value != "unknown"
    assert not c["core count"].blocker
    assert all(isinstance(x, doctor.Check) for x in checks)
