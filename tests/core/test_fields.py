"""The field tables (simrt.core.fields): the generated constants, the line and sized tables,
the stub for editors, and the codes other parts of the rig share (lifecycle, WSP valve)."""

import ast
import inspect

import cantools
import numpy as np
import pytest

from simrt.core import fields as F
from tests.conftest import ROOT

STUB = ROOT / "simrt" / "core" / "fields.pyi"


def _calls():
    """The module's own generator calls: (function, prefix, table expression source)."""
    tree = ast.parse(inspect.getsource(F))
    out = []
    for node in tree.body:
        if (isinstance(node, ast.Expr) and isinstance(node.value, ast.Call)
                and isinstance(node.value.func, ast.Name)
                and node.value.func.id.startswith("_generate")):
            fn, (prefix, table) = node.value.func.id, node.value.args
            out.append((fn, prefix.value, eval(ast.unparse(table), vars(F))))
    return out


def _generated():
    """Every name the generators define, with the value it must have, in call order."""
    const = F._const
    out = []
    for fn, prefix, table in _calls():
        if fn == "_generate":
            for i, entry in enumerate(table):
                out.append((f"{prefix}_{const(entry[0])}", i))
                for k, c in enumerate(entry[3] if len(entry) > 3 else ()):
                    out.append((f"{prefix}_{const(entry[0])}_{const(c)}", k))
        elif fn == "_generate_lines":
            offsets, total = F.lines(table)
            for group in table:
                for entry in group:
                    out.append((f"{prefix}_{const(entry[0])}", offsets[entry[0]]))
                    for k, c in enumerate(entry[3] if len(entry) > 3 else ()):
                        out.append((f"{prefix}_{const(entry[0])}_{const(c)}", k))
            out.append((f"N_{prefix}", total))
        else:
            at = 0
            for name, size, *_ in table:
                out.append((f"{prefix}_{const(name)}", at))
                at += size
            out.append((f"N_{prefix}", at))
    for k, (name, *_) in enumerate(F.STATUS_BITS):
        out.append((f"STATUS_{const(name)}", 1 << k))
    return out


def test_the_stub_is_current():
    assert STUB.read_text() == F.stub(), (
        "simrt/core/fields.pyi is stale; regenerate with `python -c \"from simrt.core import "
        "fields as F; open('simrt/core/fields.pyi','w').write(F.stub())\"`")


def test_the_stub_names_every_generated_constant():
    text = STUB.read_text()
    for name, _ in _generated():
        assert f"\n{name}: int\n" in text, name


def test_generated_constants_are_unique_and_hold_their_values():
    """A later generator silently overwrites an earlier name: no generated name may repeat,
    nor shadow a constant the module assigns by hand."""
    gen = _generated()
    used = {id(t) for _, _, t in _calls()} | {id(g) for fn, _, t in _calls()
                                               if fn == "_generate_lines" for g in t}
    tables = [n for n in vars(F) if n.endswith(("_FIELDS", "_LINES"))]
    assert len(tables) > 20
    for n in tables:  # every table has its constants generated (the parse found them all)
        assert id(getattr(F, n)) in used, n
    names = [n for n, _ in gen]
    dup = sorted({n for n in names if names.count(n) > 1})
    assert not dup, dup
    tree = ast.parse(inspect.getsource(F))
    assigned = {t.id for node in tree.body if isinstance(node, ast.Assign)
                for t in node.targets if isinstance(t, ast.Name)}
    assert not assigned & set(names), assigned & set(names)
    for name, value in gen:
        assert getattr(F, name) == value, name
        assert type(getattr(F, name)) is int, name  # kernels compare codes as ints


def test_every_coded_field_codes_its_choices_0_to_n():
    coded = 0
    for fn, prefix, table in _calls():
        entries = [e for g in table for e in g] if fn == "_generate_lines" else table
        if fn == "_generate_sized":
            continue
        for entry in entries:
            if len(entry) < 4:
                continue
            if fn == "_generate":
                assert F.choices(table, entry[0]) == tuple(entry[3])
            for k, c in enumerate(entry[3]):
                assert getattr(F, f"{prefix}_{F._const(entry[0])}_{F._const(c)}") == k
                if fn == "_generate":
                    assert F.code(table, entry[0], c) == k
            coded += 1
    assert coded >= 15
    assert F.B_KIND_WHEELSET == F.choices(F.BODY_FIELDS, "kind").index("wheelset")
    assert F.M_CONTACT_STAGES_MOVED == F.code(F.SCALAR_FIELDS, "contact_stages", "moved")
    assert F.L_LAW_KALKER_SHE == F.choices(F.LAW_FIELDS, "law").index("kalker-she")  # '-' -> _


def test_code_and_choices_errors_name_the_field():
    with pytest.raises(ValueError, match=r"wsp: 'open' is not one of 'apply', 'hold', 'vent'"):
        F.code(F.AXLE_IN_FIELDS, "wsp", "open")
    with pytest.raises(KeyError, match="not coded"):
        F.choices(F.AXLE_IN_FIELDS, "traction")
    with pytest.raises(KeyError, match="no field 'valve'"):
        F.choices(F.AXLE_IN_FIELDS, "valve")
    assert F.names(F.AXLE_IN_FIELDS) == ("wsp", "traction", "p_meas", "ecu_valid")


def test_lines_start_each_group_on_a_new_cache_line():
    assert F.CTL_LINE * np.dtype(np.int64).itemsize == 64
    groups = (tuple((f"a{k}", "-", "") for k in range(3)), (("b", "-", ""),),
              tuple((f"c{k}", "-", "") for k in range(9)), (("d", "-", ""),))
    at, total = F.lines(groups)
    assert (at["a0"], at["a2"], at["b"], at["c0"], at["c8"], at["d"]) == (0, 2, 8, 16, 24, 32)
    assert total == 40  # whole lines: the last group pads its line
    assert F.lines(()) == ({}, 0)


def _line(word):
    return word // F.CTL_LINE


def test_words_of_different_writers_never_share_a_line():
    # the loop's I/O seqlocks: bridge -> loop, loop -> bridges, supervisor -> bridges
    assert len({_line(F.IO_IN), _line(F.IO_OUT), _line(F.IO_RIG)}) == 3
    assert F.N_IO == 3 * F.CTL_LINE
    # a ring: read-only words, the producer's, the consumer's
    assert len({_line(F.RG_CAPACITY), _line(F.RG_HEAD), _line(F.RG_TAIL)}) == 3
    assert _line(F.RG_HEAD) == _line(F.RG_DROPPED) == _line(F.RG_FAULT)
    assert _line(F.RG_CAPACITY) == _line(F.RG_WIDTH) == _line(F.RG_POLICY)
    # the control segment: the header on whole lines, worker lines after it
    assert F.CTL_HEAD % F.CTL_LINE == 0 and F.CTL_HEAD >= len(F.CTL_FIELDS)
    assert max(getattr(F, f"X_{F._const(n)}") for n in F.names(F.CTL_FIELDS)) < F.CTL_HEAD
    assert len(F.WORKER_FIELDS) <= F.CTL_LINE  # one worker, one line
    assert F.N_SUP % F.CTL_LINE == 0 and max(F.SUP_STATE, F.SUP_REASON) < F.N_SUP


def test_the_scratch_table_is_packed_in_order():
    offsets = [getattr(F, f"SCR_{F._const(n)}") for n, *_ in F.SCRATCH_FIELDS]
    sizes = [size for _, size, *_ in F.SCRATCH_FIELDS]
    assert offsets[0] == 0 and all(s > 0 for s in sizes)
    assert all(b > a for a, b in zip(offsets, offsets[1:], strict=False))
    assert [b - a for a, b in zip(offsets, offsets[1:], strict=False)] == sizes[:-1]
    assert F.N_SCR == sum(sizes) == offsets[-1] + sizes[-1]
    # what the kernels slice by consecutive offsets (dynamics._wheel, keep)
    assert F.SCR_FORCE - F.SCR_PATCH == F.MAX_PATCHES * F.N_PATCH
    assert F.SCR_BASE - F.SCR_FORCE == F.MAX_PATCHES * F.N_FORCE
    assert F.SCR_BASE_N - F.SCR_BASE == F.MAX_PATCHES * F.N_PATCH
    assert (F.SCR_BASE_PAIR, F.SCR_SEARCHES) == (F.SCR_BASE_N + 1, F.SCR_BASE_N + 2)
    assert F.SCR_STRIPS - F.SCR_KEEP == F.N_POSE + 3 + F.MAX_PATCHES * F.N_PATCH
    assert F.N_SCR - F.SCR_STRIPS == F.N_STRIP_WORK  # strips.wheel's storage, in one piece


def test_status_bits_are_distinct_powers_of_two():
    bits = [getattr(F, f"STATUS_{F._const(n)}") for n, *_ in F.STATUS_BITS]
    assert bits == [1, 2, 4, 8, 16]
    assert (F.STATUS_NAN, F.STATUS_DERAIL, F.STATUS_LOSS, F.STATUS_KERNEL,
            F.STATUS_COARSE) == (1, 2, 4, 8, 16)


def test_the_lifecycle_codes_are_the_same_everywhere():
    from simrt.runtime.io import Lifecycle

    assert tuple(s.name.lower() for s in Lifecycle) == F.LIFECYCLE
    assert [int(s) for s in Lifecycle] == list(range(len(F.LIFECYCLE)))
    assert F.choices(F.SUP_FIELDS, "state") == F.LIFECYCLE
    db = cantools.database.load_file(str(ROOT / "config" / "can" / "simrt_rig.dbc"))
    sig = db.get_message_by_name("SIM_Status").get_signal_by_name("SimState")
    by_name = {str(v): int(k) for k, v in sig.choices.items()}
    for state in F.LIFECYCLE:
        assert by_name[state] == Lifecycle[state.upper()], state
        assert by_name[state] == getattr(F, f"SUP_STATE_{F._const(state)}")


def test_the_wsp_valve_codes_are_the_same_everywhere():
    from hil_bridge.can.ecu.wsp import VALVE_HOLD, VALVE_NONE, VALVE_VENT

    assert (VALVE_NONE, VALVE_HOLD, VALVE_VENT) == (F.AI_WSP_APPLY, F.AI_WSP_HOLD,
                                                    F.AI_WSP_VENT)
    db = cantools.database.load_file(str(ROOT / "config" / "can" / "simrt_rig.dbc"))
    for k in range(1, 5):
        sig = db.get_message_by_name("WSP_Valves").get_signal_by_name(f"Valve{k}")
        names = {int(c): str(v) for c, v in sig.choices.items()}
        # the bus says "none" for the normal application
        assert (names[F.AI_WSP_APPLY], names[F.AI_WSP_HOLD], names[F.AI_WSP_VENT]) == (
            "none", "hold", "vent")
