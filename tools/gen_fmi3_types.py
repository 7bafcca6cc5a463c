#!/usr/bin/env python3
"""Generates src/fmi/sys.rs, the FMI 3.0 C types, from the standard's headers.

Run once when the headers change (they are the FMI 3.0 release headers, fmi3PlatformTypes.h,
fmi3FunctionTypes.h, fmi3Functions.h; any copy of them will do, e.g. the one in the
fmi-sys 0.6.0 crate's `fmi-standard3/headers` or the modelica/fmi-standard v3.0.x tag):

    python3 tools/gen_fmi3_types.py HEADER_DIR > src/fmi/sys.rs && cargo fmt

No libclang and no bindgen: the headers are regular enough (one `typedef` per type, one
`...TYPE` function typedef per function) for a few regular expressions, and the result is
committed, so building the crate needs neither this script nor the headers. The names and
shapes follow what bindgen produces for the same headers (enumerators `fmi3Status_fmi3OK`,
function typedefs as `Option<unsafe extern "C" fn …>`), so `--features fmi-sys-check`
can compare every type against the fmi-sys crate's bindgen output at compile time.
"""

import pathlib
import re
import sys

# C scalar types of fmi3PlatformTypes.h and <stddef.h>/<stdint.h> → Rust.
C_SCALARS = {
    "void*": "*mut ::std::ffi::c_void",
    "uint32_t": "u32",
    "float": "f32",
    "double": "f64",
    "int8_t": "i8",
    "uint8_t": "u8",
    "int16_t": "i16",
    "uint16_t": "u16",
    "int32_t": "i32",
    "uint32_t": "u32",
    "int64_t": "i64",
    "uint64_t": "u64",
    "bool": "bool",
    "char": "::std::ffi::c_char",
    "const fmi3Char*": "*const fmi3Char",
    "const fmi3Byte*": "*const fmi3Byte",
}


def strip_comments(text):
    text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
    return re.sub(r"//[^\n]*", " ", text)


def rust_type(base):
    return {"size_t": "usize", "char": "::std::ffi::c_char", "void": "::std::ffi::c_void"}.get(
        base, base
    )


def param(p):
    """One C parameter → Rust type (arrays and pointers become raw pointers)."""
    p = " ".join(p.split())
    const = p.startswith("const ")
    if const:
        p = p[len("const "):]
    array = p.endswith("[]")
    if array:
        p = p[:-2].strip()
    # 'type name', 'type* name', 'type *name'
    m = re.fullmatch(r"(\w+)\s*(\*?)\s*(\*?)\s*(\w+)", p)
    if not m:
        raise ValueError(f"cannot parse parameter {p!r}")
    base, star1, star2, _name = m.groups()
    t = rust_type(base)
    ptrs = len(star1) + len(star2) + (1 if array else 0)
    for _ in range(ptrs):
        t = f"*{'const' if const else 'mut'} {t}"
        const = False
    return t


def fn_sig(params, ret):
    params = params.strip()
    args = [] if params in ("", "void") else [param(p) for p in params.split(",")]
    sig = f'unsafe extern "C" fn({", ".join(args)})'
    if ret == "const char*":
        sig += " -> *const ::std::ffi::c_char"
    elif ret != "void":
        sig += f" -> {ret}"
    return sig


def main(dir_):
    d = pathlib.Path(dir_)
    platform = strip_comments((d / "fmi3PlatformTypes.h").read_text())
    ftypes = strip_comments((d / "fmi3FunctionTypes.h").read_text())
    functions = (d / "fmi3Functions.h").read_text()
    version = re.search(r'#define\s+fmi3Version\s+"([^"]+)"', functions).group(1)

    out = []
    w = out.append
    w("//! FMI 3.0 C types, generated from the standard's headers (fmi3PlatformTypes.h,")
    w("//! fmi3FunctionTypes.h, fmi3Functions.h of FMI " + version + ") by")
    w("//! `python3 tools/gen_fmi3_types.py HEADER_DIR > src/fmi/sys.rs && cargo fmt`.")
    w("//! Do not edit by hand: regenerate. No libclang or bindgen at build time; with")
    w("//! `--features fmi-sys-check` each type is compared with the fmi-sys crate's at compile time.")
    w("")
    w("#![allow(non_upper_case_globals, non_camel_case_types, non_snake_case, dead_code)]")
    w("")
    w("/// `fmi3Version` (fmi3Functions.h), NUL-terminated.")
    w(f'pub const fmi3Version: &[u8; {len(version) + 1}] = b"{version}\\0";')
    w("")
    names = []
    for m in re.finditer(r"typedef\s+(.+?)\s+(fmi3\w+)\s*;", platform):
        c, name = " ".join(m.group(1).split()), m.group(2)
        w(f"pub type {name} = {C_SCALARS[c]};")
        names.append(name)
    w("")
    for m in re.finditer(r"#define\s+(fmi3\w+)\s+(true|false)", platform):
        w(f"pub const {m.group(1)}: bool = {m.group(2)};")
    w("")
    for m in re.finditer(r"typedef\s+enum\s*\{([^}]*)\}\s*(\w+)\s*;", ftypes):
        body, name = m.group(1), m.group(2)
        w(f"pub type {name} = ::std::ffi::c_uint;")
        names.append(name)
        for i, e in enumerate(x.strip() for x in body.split(",") if x.strip()):
            w(f"pub const {name}_{e}: {name} = {i};")
        w("")
    for m in re.finditer(r"typedef\s+void\s*\(\s*\*\s*(\w+)\s*\)\s*\(([^)]*)\)\s*;", ftypes):
        name, params = m.group(1), m.group(2)
        w(f"pub type {name} = ::std::option::Option<{fn_sig(params, 'void')}>;")
        names.append(name)
    w("")
    fns = list(
        re.finditer(r"typedef\s+(const char\*|\w+)\s+(fmi3\w+TYPE)\s*\(([^)]*)\)\s*;", ftypes)
    )
    for m in fns:
        ret, name, params = m.group(1), m.group(2), m.group(3)
        w(f"pub type {name} = ::std::option::Option<{fn_sig(params, ret)}>;")
        names.append(name)
    if len(fns) != 75:
        raise SystemExit(f"expected the 75 function types of FMI 3.0, found {len(fns)}")
    w("")
    w("/// Every type above equals the fmi-sys crate's (bindgen over the same headers).")
    w('#[cfg(feature = "fmi-sys-check")]')
    w("mod against_fmi_sys {")
    w("    use fmi_sys::fmi3 as theirs;")
    for n in names:
        w(f"    const _: fn(super::{n}) -> theirs::{n} = |x| x;")
    w("    const _: &[u8; 4] = theirs::fmi3Version;")
    w("}")
    sys.stdout.write("\n".join(out) + "\n")


if __name__ == "__main__":
    main(sys.argv[1])
