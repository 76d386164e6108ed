"""Read what can be checked of a shared library without running it: file format,
machine, exported symbols and the libraries it needs, for ELF (Linux), PE (Windows)
and Mach-O (macOS) files, in pure Python.

Only the parts needed for that are parsed: ELF64 little-endian (section headers,
.dynsym, .dynamic), PE32+ (export and import directories), 64-bit Mach-O
(LC_SYMTAB, LC_LOAD_DYLIB).
"""
from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["BinaryInfo", "inspect_binary"]


@dataclass
class BinaryInfo:
    """format: 'ELF', 'PE' or 'Mach-O'; machine: 'x86_64' or 'aarch64';
    exports: names of the defined, exported functions (Mach-O without the leading
    underscore); needed: the shared libraries it loads (DT_NEEDED, imported DLLs,
    LC_LOAD_DYLIB paths)."""

    format: str
    machine: str
    exports: set[str] = field(default_factory=set)
    needed: list[str] = field(default_factory=list)


def _cstr(data: bytes, offset: int) -> str:
    end = data.index(b"\0", offset)
    return data[offset:end].decode("utf-8", "replace")


def _elf(data: bytes) -> BinaryInfo:
    if data[4] != 2 or data[5] != 1:
        raise ValueError("only 64-bit little-endian ELF files are read")
    machine = {0x3E: "x86_64", 0xB7: "aarch64"}.get(struct.unpack_from("<H", data, 18)[0], "unknown")
    shoff, = struct.unpack_from("<Q", data, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", data, 0x3A)
    sections = [struct.unpack_from("<IIQQQQIIQQ", data, shoff + k * shentsize) for k in range(shnum)]
    info = BinaryInfo("ELF", machine)
    for name, type_, flags, addr, off, size, link, inf, align, entsize in sections:
        strtab = sections[link]
        if type_ == 11:  # SHT_DYNSYM
            for k in range(size // entsize):
                st_name, st_info, st_other, st_shndx, st_value, st_size = struct.unpack_from(
                    "<IBBHQQ", data, off + k * entsize)
                bind, kind, visibility = st_info >> 4, st_info & 0xF, st_other & 0x3
                if st_shndx != 0 and bind in (1, 2) and kind == 2 and visibility == 0:
                    info.exports.add(_cstr(data, strtab[4] + st_name))
        elif type_ == 6:  # SHT_DYNAMIC
            for k in range(size // 16):
                tag, value = struct.unpack_from("<qQ", data, off + 16 * k)
                if tag == 1:  # DT_NEEDED
                    info.needed.append(_cstr(data, strtab[4] + value))
                elif tag == 0:
                    break
    return info


def _pe(data: bytes) -> BinaryInfo:
    pe, = struct.unpack_from("<I", data, 0x3C)
    if data[pe:pe + 4] != b"PE\0\0":
        raise ValueError("not a PE file")
    machine_code, n_sections, _, _, _, opt_size, _ = struct.unpack_from("<HHIIIHH", data, pe + 4)
    machine = {0x8664: "x86_64", 0xAA64: "aarch64"}.get(machine_code, "unknown")
    opt = pe + 24
    if struct.unpack_from("<H", data, opt)[0] != 0x20B:
        raise ValueError("only PE32+ (64-bit) files are read")
    dirs = opt + 112
    export_rva, _ = struct.unpack_from("<II", data, dirs)
    import_rva, _ = struct.unpack_from("<II", data, dirs + 8)
    table = opt + opt_size
    sections = []
    for k in range(n_sections):
        vsize, vaddr, rawsize, rawptr = struct.unpack_from("<IIII", data, table + 40 * k + 8)
        sections.append((vaddr, max(vsize, rawsize), rawptr))

    def offset(rva: int) -> int:
        for vaddr, size, rawptr in sections:
            if vaddr <= rva < vaddr + size:
                return rva - vaddr + rawptr
        raise ValueError(f"RVA {rva:#x} is in no section")

    info = BinaryInfo("PE", machine)
    if export_rva:
        e = offset(export_rva)
        n_names, = struct.unpack_from("<I", data, e + 24)
        names_rva, = struct.unpack_from("<I", data, e + 32)
        for k in range(n_names):
            name_rva, = struct.unpack_from("<I", data, offset(names_rva) + 4 * k)
            info.exports.add(_cstr(data, offset(name_rva)))
    if import_rva:
        d = offset(import_rva)
        while True:
            name_rva = struct.unpack_from("<I", data, d + 12)[0]
            if name_rva == 0:
                break
            info.needed.append(_cstr(data, offset(name_rva)))
            d += 20
    return info


def _macho(data: bytes) -> BinaryInfo:
    magic, cputype, _, _, ncmds, _, _, _ = struct.unpack_from("<IiiIIIII", data, 0)
    if magic != 0xFEEDFACF:
        raise ValueError("only 64-bit little-endian Mach-O files are read")
    machine = {0x01000007: "x86_64", 0x0100000C: "aarch64"}.get(cputype, "unknown")
    info = BinaryInfo("Mach-O", machine)
    at = 32
    for _ in range(ncmds):
        cmd, size = struct.unpack_from("<II", data, at)
        if cmd == 0x2:  # LC_SYMTAB
            symoff, nsyms, stroff, _ = struct.unpack_from("<IIII", data, at + 8)
            for k in range(nsyms):
                strx, type_, sect, _, _ = struct.unpack_from("<IBBHQ", data, symoff + 16 * k)
                if type_ & 0xE0:  # debugging entry
                    continue
                if type_ & 0x01 and (type_ & 0x0E) == 0x0E and sect != 0:  # N_EXT, N_SECT
                    name = _cstr(data, stroff + strx)
                    info.exports.add(name[1:] if name.startswith("_") else name)
        elif cmd in (0xC, 0x80000018):  # LC_LOAD_DYLIB, LC_LOAD_WEAK_DYLIB
            name_offset, = struct.unpack_from("<I", data, at + 8)
            info.needed.append(_cstr(data, at + name_offset))
        at += size
    return info


def inspect_binary(path) -> BinaryInfo:
    """:class:`BinaryInfo` of the shared library at ``path`` (ValueError if its format is
    not one of those read here)."""
    data = Path(path).read_bytes()
    if data[:4] == b"\x7fELF":
        return _elf(data)
    if data[:2] == b"MZ":
        return _pe(data)
    if data[:4] == b"\xcf\xfa\xed\xfe":
        return _macho(data)
    raise ValueError(f"{path}: not an ELF, PE or Mach-O file (starts with {data[:4]!r})")
