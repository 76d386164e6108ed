"""C source of one exported model (``trackcore_model.c``): the constant tc_model the
core steps, with the modal data and the variable table.  Floats are written with
Python's shortest round-trip representation (``repr``), which every correctly
rounding C compiler reads back to the same double."""
from __future__ import annotations

import math

import numpy as np

from .modal import RealModalForm

__all__ = ["c_string", "c_double", "model_source", "KIND_CODES", "TYPE_CODES"]

TYPE_CODES = {"Real": "TC_REAL", "Integer": "TC_INTEGER", "Boolean": "TC_BOOLEAN", "String": "TC_STRING"}
KIND_CODES = {"input": "TC_INPUT", "output": "TC_OUTPUT", "parameter": "TC_PARAMETER",
              "calculatedParameter": "TC_CALCULATED", "independent": "TC_TIME"}


def c_string(text: str) -> str:
    """A C string literal of ``text`` (UTF-8 bytes, non-printable ones as octal escapes)."""
    out = []
    for byte in text.encode("utf-8"):
        ch = chr(byte)
        if ch in '\\"':
            out.append("\\" + ch)
        elif 32 <= byte < 127 and ch != "?":  # '?' escaped: no trigraphs
            out.append(ch)
        else:
            out.append(f"\\{byte:03o}")
    return '"' + "".join(out) + '"'


def c_double(value: float) -> str:
    """A C double literal that reads back exactly (finite values only)."""
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"cannot write the non-finite number {value!r} into the model data")
    text = repr(value)
    return text if any(c in text for c in ".eE") else text + ".0"


def _array(name: str, values: np.ndarray, per_line: int = 4) -> tuple[str, str]:
    """(declaration, pointer expression) of a static const double array (NULL if empty)."""
    flat = np.asarray(values, dtype=float).ravel()
    if flat.size == 0:
        return "", "NULL"
    lines = []
    for k in range(0, flat.size, per_line):
        lines.append("    " + ", ".join(c_double(v) for v in flat[k:k + per_line]) + ",")
    return f"static const double {name}[{flat.size}] = {{\n" + "\n".join(lines) + "\n};\n", name


def _wheel_source(wheel) -> list[str]:
    """Declarations of a wheel-on-track model's data (``WHEEL``, see tc_wheel)."""
    parts, pointers = [], []
    for name, values in (("WHEEL_LAMBDA", wheel.lam), ("WHEEL_BM", wheel.bm), ("WHEEL_CD", wheel.cd),
                         ("WHEEL_CV", wheel.cv)):
        declaration, pointer = _array(name, values)
        parts.append(declaration)
        pointers.append(pointer)
    n_table, start, step, table_pointers, done = [], [], [], [], {}
    for i, table in enumerate(list(wheel.tables) + [None] * (2 - len(wheel.tables))):
        if table is None:
            n_table.append(0), start.append(0.0), step.append(1.0), table_pointers.append("NULL")
            continue
        if id(table) not in done:
            declaration, done[id(table)] = _array(f"IRREGULARITY_TABLE_{i}", table.values)
            parts.append(declaration)
        n_table.append(table.values.size), start.append(table.start), step.append(table.step)
        table_pointers.append(done[id(table)])
    numbers = ", ".join(c_double(v) for v in (wheel.hertz_constant, wheel.static_load, wheel.static_compression,
                                              wheel.max_step, wheel.speed))
    minv = ", ".join(c_double(v) for v in np.asarray(wheel.minv, dtype=float).ravel())
    parts.append(
        "static const tc_wheel WHEEL = {\n"
        f"    {wheel.n_contacts}, {wheel.n_modes}, {', '.join(pointers)},\n"
        f"    {c_double(wheel.wheel_mass)}, {{{minv}}},\n"
        f"    {numbers},\n"
        f"    {{{n_table[0]}, {n_table[1]}}}, {{{c_double(start[0])}, {c_double(start[1])}}}, "
        f"{{{c_double(step[0])}, {c_double(step[1])}}}, {{{table_pointers[0]}, {table_pointers[1]}}},\n"
        f"    {c_double(wheel.force_limit)}, {c_double(wheel.irregularity_limit)}, {c_double(wheel.max_substeps)}\n"
        "};\n")
    return parts


def model_source(modal: RealModalForm, table: list[dict], *, model_identifier: str, token: str, fingerprint: int,
                 input_limit: float, input_unit: str, header_comment: str, wheel=None) -> str:
    """``trackcore_model.c`` for ``modal`` and the variable ``table`` (dicts with name,
    type, kind ('input', 'output', 'parameter', 'calculatedParameter', 'independent'),
    index, real, int, string: see trackcore_core.h, tc_variable).  ``wheel``: the
    :class:`~trackcore.export.wheel.WheelData` of a wheel-on-track model (``modal`` then
    empty, with its inputs and outputs)."""
    parts = ["/* " + "\n * ".join(header_comment.splitlines()) + " */", '#include "trackcore_core.h"', ""]
    if wheel is not None:
        parts += _wheel_source(wheel)
    pointers = []
    for name, values in (("PAIR_LAMBDA", modal.pair_lambda), ("PAIR_B", modal.pair_b), ("PAIR_C", modal.pair_c),
                         ("REAL_LAMBDA", modal.real_lambda), ("REAL_B", modal.real_b), ("REAL_C", modal.real_c)):
        declaration, pointer = _array(name, values)
        if declaration:
            parts.append(declaration)
        pointers.append(pointer)
    rows = []
    for v in table:
        string = c_string(v["string"]) if v.get("string") is not None else "NULL"
        rows.append(f"    {{{c_string(v['name'])}, {TYPE_CODES[v['type']]}, {KIND_CODES[v['kind']]}, {int(v['index'])}, "
                    f"{c_double(v.get('real', 0.0))}, {int(v.get('int', 0))}L, {string}}},")
    parts.append(f"static const tc_variable VARIABLES[{len(table)}] = {{\n" + "\n".join(rows) + "\n};\n")
    parts.append(
        "const tc_model tc_model_data = {\n"
        f"    {c_string(model_identifier)},\n"
        f"    {c_string(token)},\n"
        f"    0x{fingerprint:016x}ull,\n"
        f"    {modal.n_states if wheel is None else wheel.n_states}, {modal.n_pairs}, {modal.n_real}, "
        f"{modal.n_inputs}, {modal.n_outputs},\n"
        f"    {', '.join(pointers)},\n"
        f"    {c_double(input_limit)},\n"
        f"    {c_string(input_unit)},\n"
        f"    {len(table)},\n"
        "    VARIABLES,\n"
        f"    {'NULL' if wheel is None else '&WHEEL'}\n"
        "};\n")
    return "\n".join(parts)
