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
    table = wheel.table
    if table is not None:
        declaration, table_pointer = _array("IRREGULARITY_TABLE", table.values)
        parts.append(declaration)
        n_table, start, step = table.values.size, table.start, table.step
    else:
        table_pointer, n_table, start, step = "NULL", 0, 0.0, 1.0
    numbers = ", ".join(c_double(v) for v in (wheel.wheel_mass, wheel.hertz_constant, wheel.static_load,
                                              wheel.static_compression, wheel.max_step, wheel.speed))
    parts.append(
        "static const tc_wheel WHEEL = {\n"
        f"    {wheel.n_modes}, {', '.join(pointers)},\n"
        f"    {numbers},\n"
        f"    {n_table}, {c_double(start)}, {c_double(step)}, {table_pointer},\n"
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
