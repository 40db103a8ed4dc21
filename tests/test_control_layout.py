"""Where the compiled laws read their gains: only at offsets their own gains dataclass defines.

A law reads its packed gains (``Gains.pack()``, the fields in declaration order, a per-joint
field 3 slots, a scalar or a choice 1) by module constants ``G_<FIELD>`` derived from its
dataclass, and shared code (``smc_lanes``, the network) by offset tuples ``G_<GROUP>`` its caller
derives from its own dataclass for the fields ``<GROUP>_FIELDS``. This file checks that contract
from outside: the offsets are recomputed here from the fields, and the law modules' source is
scanned for subscripts of a gains array, so a literal offset, an offset into another law's
layout or a read past a field (or past the packed vector) fails here, not as wrong torques.

Also here: integer and flag gains, and laws compiled on first use rather than at import.
"""

from __future__ import annotations

import ast
import importlib
import json
import os
import pkgutil
import subprocess
import sys
from dataclasses import fields
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

import cyltrack.control as control
from cyltrack import CylindricalArm
from cyltrack.control import REGISTRY, make
from cyltrack.control.abi import LAW_SIGNATURE
from cyltrack.control.base import Gains

#: the names a kernel gives a packed gains vector
GAINS_NAMES = {"g", "gains"}


def _modules() -> dict[str, ModuleType]:
    return {m.name: importlib.import_module(f"cyltrack.control.{m.name}")
            for m in pkgutil.iter_modules(control.__path__)}


def _law_gains() -> dict[str, type[Gains]]:
    """law module name → the gains dataclass its controller packs."""
    return {cls.__module__.rsplit(".", 1)[1]: cls.gains_type for cls in REGISTRY.values()}


def _layout(gtype: type[Gains]) -> tuple[dict[str, tuple[int, int]], int]:
    """field → (offset, width) and the packed size, from the default instance's values."""
    g = gtype()
    out, at = {}, 0
    for f in fields(g):
        width = 3 if isinstance(getattr(g, f.name), tuple) else 1
        out[f.name] = (at, width)
        at += width
    return out, at


def _field_groups() -> dict[str, tuple[str, ...]]:
    """``<GROUP>_FIELDS`` tuples defined anywhere in the control package."""
    groups = {}
    for mod in _modules().values():
        for name, val in vars(mod).items():
            if name.endswith("_FIELDS") and isinstance(val, tuple):
                groups[name[:-len("_FIELDS")]] = val
    return groups


def test_layout_is_the_field_order_as_packed() -> None:
    """``offsets`` and ``packed_size`` agree with the fields and with ``pack()``."""
    for cls in REGISTRY.values():
        gtype = cls.gains_type
        layout, size = _layout(gtype)
        g = gtype()
        packed = g.pack()
        assert gtype.packed_size() == size == packed.shape[0]
        names = tuple(layout)
        assert gtype.offsets(*names) == tuple(layout[n][0] for n in names)
        for name, (at, width) in layout.items():
            val = getattr(g, name)
            if name in gtype._choices:
                val = gtype._choices[name].index(val)
            np.testing.assert_array_equal(packed[at:at + width], np.atleast_1d(val), name)


def test_unknown_field_offset_is_rejected_by_name() -> None:
    from cyltrack.control.smc import SMCGains

    with pytest.raises(ValueError, match=r"SMCGains: no gain field 'gamma'.*known"):
        SMCGains.offsets("lam", "gamma")


def test_module_offsets_are_those_of_their_dataclass() -> None:
    """(a) Every ``G_<FIELD>`` of a law module is that field's offset in the module's own gains
    dataclass, every ``G_<GROUP>`` the offsets of ``<GROUP>_FIELDS`` there, ``G_CONSTANTS`` the
    packed gains' length rounded up to a cache line of 8 doubles (where ``Controller.constants()``
    start in ``law_gains()``); modules
    without a gains dataclass define no offsets (they take them from their caller)."""
    law_gains = _law_gains()
    groups = _field_groups()
    wrong = []
    for mod_name, mod in _modules().items():
        consts = {k: v for k, v in vars(mod).items() if k.startswith("G_")}
        if mod_name not in law_gains:
            wrong += [f"{mod_name}.{k}: a module with no gains dataclass" for k in consts]
            continue
        gtype = law_gains[mod_name]
        layout, size = _layout(gtype)
        for k, v in consts.items():
            if k == "G_CONSTANTS":  # where the controller's constants follow the packed gains
                line = -(-size // 8) * 8  # the next cache line of doubles
                if v != line:
                    wrong.append(f"{mod_name}.{k} = {v}, the packed gains end at {size}, the "
                                 f"next cache line at {line}")
            elif isinstance(v, int) and not isinstance(v, bool):
                field = k[2:].lower()
                if field not in layout:
                    wrong.append(f"{mod_name}.{k}: {gtype.__name__} has no field {field!r}")
                elif v != layout[field][0]:
                    wrong.append(f"{mod_name}.{k} = {v}, {field!r} is at {layout[field][0]}")
            elif isinstance(v, tuple) and all(type(x) is int for x in v):
                group = groups.get(k[2:])
                if group is None:
                    wrong.append(f"{mod_name}.{k}: no {k[2:]}_FIELDS names its fields")
                elif any(f not in layout for f in group):
                    wrong.append(f"{mod_name}.{k}: {gtype.__name__} lacks some of {group}")
                elif v != tuple(layout[f][0] for f in group):
                    wrong.append(f"{mod_name}.{k} = {v}, {group} are at "
                                 f"{tuple(layout[f][0] for f in group)}")
            else:
                wrong.append(f"{mod_name}.{k}: not an offset or a tuple of offsets ({v!r})")
    assert not wrong, wrong


def _is_literal(node: ast.expr) -> bool:
    """An integer literal or arithmetic on literals only (``3``, ``10 + 2``, ``-1``)."""
    if isinstance(node, ast.Constant):
        return True
    if isinstance(node, ast.UnaryOp):
        return _is_literal(node.operand)
    if isinstance(node, ast.BinOp):
        return _is_literal(node.left) and _is_literal(node.right)
    if isinstance(node, ast.Slice):
        return all(p is None or _is_literal(p) for p in (node.lower, node.upper))
    return False


def _gains_subscripts(mod: ModuleType) -> list[tuple[ast.Subscript, ast.FunctionDef | None]]:
    """Every subscript of a gains array in ``mod``, with the function it is in."""
    tree = ast.parse(Path(mod.__file__ or "").read_text(encoding="utf-8"))
    found: list[tuple[ast.Subscript, ast.FunctionDef | None]] = []

    def visit(node: ast.AST, fn: ast.FunctionDef | None) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.Subscript) and isinstance(child.value, ast.Name) \
                    and child.value.id in GAINS_NAMES:
                found.append((child, fn))
            visit(child, child if isinstance(child, ast.FunctionDef) else fn)

    visit(tree, None)
    return found


def _passed_offsets(fn: ast.FunctionDef) -> set[str]:
    """The names in ``fn`` that hold offsets its caller passed: its parameters, and the names a
    parameter is unpacked into (``o_lam, o_k = at``)."""
    params = {a.arg for a in fn.args.args}
    names = set(params)
    for node in ast.walk(fn):
        if isinstance(node, ast.Assign) and isinstance(node.value, ast.Name) \
                and node.value.id in params:
            for target in node.targets:
                elts = target.elts if isinstance(target, ast.Tuple) else [target]
                names |= {e.id for e in elts if isinstance(e, ast.Name)}
    return names


def _is_law(fn: ast.FunctionDef | None) -> bool:
    return fn is not None and any(isinstance(d, ast.Name) and d.id == "compile_law"
                                  for d in fn.decorator_list)


def test_no_gains_subscript_is_a_literal() -> None:
    """(b) No module of the control package reads a gains array at a literal offset: a law
    (a ``compile_law`` function) reads its gains at its module's ``G_`` offsets only (plus a
    joint index) or takes its constants block whole (``gains[G_CONSTANTS:]``), code shared
    between laws at offsets its caller passed in."""
    law_gains = _law_gains()
    wrong = []
    for mod_name, mod in _modules().items():
        for sub, fn in _gains_subscripts(mod):
            where = f"{mod_name}.py:{sub.lineno}: {ast.unparse(sub)}"
            idx = sub.slice
            base = idx.left if isinstance(idx, ast.BinOp) else idx
            if isinstance(idx, ast.Slice) and isinstance(idx.lower, ast.Name) \
                    and idx.lower.id == "G_CONSTANTS" and idx.upper is None and idx.step is None:
                continue  # the controller's constants block, to the vector's end
            if _is_literal(idx):
                wrong.append(where)
            elif not isinstance(base, ast.Name):
                wrong.append(where + " (not an offset name, or one plus a joint index)")
            elif base.id.startswith("G_") and mod_name in law_gains:
                continue
            elif _is_law(fn) or fn is None or base.id not in _passed_offsets(fn):
                wrong.append(where + " (not from a G_ offset or one the caller passed)")
    assert not wrong, wrong


def test_no_law_reads_past_its_fields() -> None:
    """(c) ``gains[G_F]`` and ``gains[G_F + k]`` stay inside field F (k < its width; a joint
    index only into a per-joint field) and so inside the packed vector."""
    law_gains = _law_gains()
    wrong = []
    for mod_name, gtype in law_gains.items():
        mod = _modules()[mod_name]
        layout, size = _layout(gtype)
        for sub, _ in _gains_subscripts(mod):
            idx = sub.slice
            base, add = (idx.left, idx.right) if isinstance(idx, ast.BinOp) else (idx, None)
            if not (isinstance(base, ast.Name) and base.id.startswith("G_")):
                continue  # test_no_gains_subscript_is_a_literal
            where = f"{mod_name}.py:{sub.lineno}: {ast.unparse(sub)}"
            field = base.id[2:].lower()
            if field not in layout or not isinstance(idx, ast.Name | ast.BinOp):
                wrong.append(where + " (not a field offset)")
                continue
            at, width = layout[field]
            if isinstance(idx, ast.BinOp) and not isinstance(idx.op, ast.Add):
                wrong.append(where + " (an offset is added to, nothing else)")
            elif isinstance(add, ast.Constant):
                if not 0 <= add.value < width or at + add.value >= size:
                    wrong.append(where + f" (past {field!r}, width {width})")
            elif add is not None and width != 3:
                wrong.append(where + f" (a joint index into the scalar {field!r})")
    assert not wrong, wrong


_READS_SCRIPT = """
import json, sys
import numpy as np
import cyltrack as ct
from cyltrack.control import REGISTRY

class Reads(np.ndarray):
    # the gains vector, recording every slot a law reads (plain Python: NUMBA_DISABLE_JIT=1)
    def __getitem__(self, idx):
        idxs = idx if isinstance(idx, tuple) else (idx,)
        for i in idxs:
            if isinstance(i, slice):
                self.seen.update(range(i.start or 0, self.shape[0] if i.stop is None else i.stop))
            else:
                self.seen.add(int(i))
        return np.ndarray.__getitem__(np.asarray(self), idx)

out, sizes = {}, {}
arm = ct.CylindricalArm(coulomb=(0.5, 1.0, 1.0))
for name, cls in REGISTRY.items():
    for extra in ({}, {"switch": "sign"} if "switch" in cls.gains_type().as_dict() else {},
                  {"robust": "projection", "w_max": 1e-9} if name == "asmc-nn" else {}):
        ctrl = cls(**extra)
        g = ctrl.law_gains().view(Reads)
        sizes[name] = int(g.shape[0])
        g.seen = set()
        lanes = 2
        q = np.tile([[0.1], [0.375], [0.6]], (1, lanes))
        qd = np.full((3, lanes), 0.2)
        st0 = np.asarray(ctrl.initial_state(arm.params, 1e-3), dtype=np.float64)
        state = np.tile(st0, (lanes, 1))
        tau, diag = np.zeros((3, lanes)), np.zeros((len(ctrl.diag_names), lanes))
        ref = np.array([0.2, 0.4, 0.65])
        for k in range(2):
            ctrl.law(k * 1e-3, 1e-3, q, qd, ref, np.zeros(3), np.zeros(3), g, arm.pack().copy(),
                     state, tau, diag)
        out.setdefault(name, set()).update(g.seen)
json.dump({k: [sorted(v), sizes[k]] for k, v in out.items()}, sys.stdout)
"""


def test_laws_read_only_their_packed_gains() -> None:
    """(c), run: every law in plain Python (``NUMBA_DISABLE_JIT=1``), shared code included, with
    a gains vector that records what is read, reads no slot outside ``law_gains()``: the
    packed gains, then the constants block for a law whose controller has one. Every slot of
    the block is read: for the neural laws that is a real check (the network's pass reads each
    centre and the ``s_free`` flag); FSMC takes its rule base as one slice to the vector's end,
    which the recorder counts as read whole, so for it the check is only that the slice is
    taken from ``G_CONSTANTS`` on."""
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    run = subprocess.run([sys.executable, "-c", _READS_SCRIPT], check=True, env=env,
                         timeout=300, capture_output=True, text=True)
    reads = json.loads(run.stdout)
    assert set(reads) == set(REGISTRY)
    for name, (seen, size) in reads.items():
        packed = REGISTRY[name].gains_type.packed_size()
        n_const = REGISTRY[name]().constants().shape[0]
        at = -(-packed // 8) * 8 if n_const else packed  # the constants from a cache line on
        assert size == at + n_const, (name, size, packed, n_const)
        assert seen and min(seen) >= 0 and max(seen) < size, (name, seen, size)
        assert set(range(at, size)) <= set(seen), name  # the constants, every one read
        assert not set(range(packed, at)) & set(seen), name  # the padding, never
    assert {n for n in REGISTRY if REGISTRY[n]().constants().size} == {
        "asmc-nn", "asmc-nn-paper", "fsmc"}


def test_law_gains_put_the_constants_on_a_cache_line() -> None:
    """``law_gains()``: the packed gains, zeros to the next cache line, then the constants, the
    vector itself starting on a cache line (so the constants do too); a law without constants
    gets ``pack()`` as it is."""
    for name in REGISTRY:
        ctrl = REGISTRY[name]()
        g, packed, cst = ctrl.law_gains(), ctrl.gains.pack(), ctrl.constants()
        if not cst.size:
            np.testing.assert_array_equal(g, packed)
            continue
        at = -(-packed.shape[0] // 8) * 8
        assert g.ctypes.data % 64 == 0 and g[at:].ctypes.data % 64 == 0, name
        np.testing.assert_array_equal(g[:packed.shape[0]], packed)
        assert np.all(g[packed.shape[0]:at] == 0.0), name
        np.testing.assert_array_equal(g[at:], cst)


def test_a_law_without_its_constants_raises() -> None:
    """Called with ``Gains.pack()`` alone (no centres, no rule base after it), a law with
    constants raises a clear error, compiled and in plain Python, instead of reading past the
    gains vector."""
    arm = CylindricalArm()
    for name in ("asmc-nn", "asmc-nn-paper", "fsmc"):
        ctrl = make(name)
        q, qd = np.array([[0.1], [0.375], [0.6]]), np.zeros((3, 1))
        state = np.asarray(ctrl.initial_state(arm.params, 1e-3)).reshape(1, -1).copy()
        for fn in (ctrl.law, ctrl.law.py_func):
            with pytest.raises(ValueError, match="law_gains"):
                fn(0.0, 1e-3, q, qd, np.zeros(3), np.zeros(3), np.zeros(3), ctrl.gains.pack(),
                   arm.pack().copy(), state, np.zeros((3, 1)),
                   np.zeros((len(ctrl.diag_names), 1)))


# --------------------------------------------------------------------------------------------
# integer and flag gains


def test_integer_gains_are_ints() -> None:
    g = make("asmc-nn", n_centres=40, seed=3.0).gains
    assert type(g.n_centres) is int and g.n_centres == 40  # type: ignore[attr-defined]
    assert type(g.seed) is int and g.seed == 3  # type: ignore[attr-defined]
    assert g.pack().dtype == np.float64
    for bad, why in ((2.5, "whole number"), (True, "whole number"), ("50", "whole number"),
                     (0, "> 0"), (-1, "> 0")):
        with pytest.raises(ValueError, match=rf"ASMCNNGains\.n_centres: .*{why}"):
            make("asmc-nn", n_centres=bad)
    with pytest.raises(ValueError, match=r"ASMCNNPaperGains\.seed: .*>= 0"):
        make("asmc-nn-paper", seed=-2)


def test_flag_gains_are_bools() -> None:
    assert make("pid").gains.gravity is True  # type: ignore[attr-defined]
    for val, want in ((False, False), (0, False), (1.0, True)):
        g = make("pid", gravity=val).gains
        assert g.gravity is want  # type: ignore[attr-defined]
    with pytest.raises(ValueError, match=r"PIDGains\.gravity: .*true or false.*0\.5"):
        make("pid", gravity=0.5)
    np.testing.assert_array_equal(make("pid", gravity=False).gains.pack()[
        make("pid").gains.offsets("gravity")[0]], 0.0)


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_gains_round_trip_through_their_dict(name: str) -> None:
    g = make(name).gains
    again = type(g).from_dict(g.as_dict())
    assert again == g
    assert {k: type(v) for k, v in again.as_dict().items()} == \
        {k: type(v) for k, v in g.as_dict().items()}


# --------------------------------------------------------------------------------------------
# compiled on first use


def test_controller_law_has_the_abi_compiled() -> None:
    """``controller.law`` (instance or class) is a dispatcher with LAW_SIGNATURE compiled and
    nothing else to compile: passing it to a compiled loop is a cache hit."""
    for cls in REGISTRY.values():
        for law in (cls.law, make(cls.name).law):
            assert tuple(LAW_SIGNATURE.args) in law.overloads, cls.name
            assert len(law.overloads) == 1


_LAZY_SCRIPT = """
import cyltrack.control as c
from cyltrack.control import smc, asmc_nn
assert not smc.smc_law.overloads and not asmc_nn.asmc_nn_law.overloads
law = c.make("smc").law
assert law is smc.smc_law and len(law.overloads) == 1
assert not asmc_nn.asmc_nn_law.overloads
"""


def test_laws_compile_on_first_use_not_at_import() -> None:
    env = dict(os.environ)
    env.pop("NUMBA_DISABLE_JIT", None)
    subprocess.run([sys.executable, "-c", _LAZY_SCRIPT], check=True, env=env, timeout=300)
