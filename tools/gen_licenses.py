#!/usr/bin/env python3
"""Writes fmu/documentation/licenses/: the licenses of the crates statically linked into the
FMU binary, from `cargo metadata` (not by hand).

    python3 tools/gen_licenses.py            # rewrite fmu/documentation/licenses/
    python3 tools/gen_licenses.py --check    # exit 1 when the committed files differ

The crates are those reached from demfem through normal (not dev, not build) dependencies on
x86_64-unknown-linux-gnu, without proc-macro crates (they run in the compiler and are not
linked). For each: name, version, its SPDX license expression and repository (index.html), and
the license files it ships (LICENSE*, COPYING*, NOTICE*), each distinct text once (most crates
ship the same MIT and Apache-2.0 texts), all in one file, index.html, which the packager puts
into every FMU as documentation/licenses/index.html.
"""

import hashlib
import html
import json
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
OUT = ROOT / "fmu" / "documentation" / "licenses"


def linked_packages():
    meta = json.loads(
        subprocess.run(
            [
                "cargo", "metadata", "--format-version", "1", "--offline",
                "--filter-platform", "x86_64-unknown-linux-gnu",
            ],
            cwd=ROOT, check=True, capture_output=True, text=True,
        ).stdout
    )
    pkgs = {p["id"]: p for p in meta["packages"]}
    nodes = {n["id"]: n for n in meta["resolve"]["nodes"]}
    root = meta["resolve"]["root"]
    seen, stack = set(), [root]
    while stack:
        cur = stack.pop()
        for d in nodes[cur]["deps"]:
            normal = any(k["kind"] is None for k in d["dep_kinds"])
            if not normal or d["pkg"] in seen:
                continue
            kinds = {k for t in pkgs[d["pkg"]]["targets"] for k in t["kind"]}
            if "proc-macro" in kinds:
                continue
            seen.add(d["pkg"])
            stack.append(d["pkg"])
    return sorted((pkgs[i] for i in seen), key=lambda p: (p["name"], p["version"]))


def files():
    """The files to write: relative path → bytes."""
    out = {}
    rows = []
    texts_by_hash = {}
    for p in linked_packages():
        key = f"{p['name']}-{p['version']}"
        src = pathlib.Path(p["manifest_path"]).parent
        texts = sorted(
            f for f in src.iterdir()
            if f.is_file() and f.name.upper().startswith(("LICENSE", "LICENCE", "COPYING", "NOTICE"))
        )
        links = []
        for f in texts:
            data = f.read_bytes()
            h = hashlib.sha256(data).hexdigest()[:16]
            texts_by_hash.setdefault(h, data.decode("utf-8", "replace"))
            links.append(f'<a href="#t{h}">{html.escape(f.name)}</a>')
        links = ", ".join(links)
        rows.append(
            f"<tr><td>{html.escape(p['name'])}</td><td>{html.escape(p['version'])}</td>"
            f"<td>{html.escape(p.get('license') or p.get('license_file') or '(none stated)')}</td>"
            f"<td>{html.escape(p.get('repository') or '')}</td><td>{links or '(no license file in the crate)'}</td></tr>"
        )
    out["index.html"] = (
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head><meta charset=\"utf-8\"><title>demfem: licenses</title>"
        "<link rel=\"stylesheet\" href=\"../style.css\"></head>\n<body>\n<h1>Crates linked into the FMU binary</h1>\n"
        "<p>demfem itself is MIT-licensed. The binary statically links these crates (normal dependencies "
        "on x86_64-unknown-linux-gnu, proc-macros excluded), generated from <code>cargo metadata</code> by "
        "<code>tools/gen_licenses.py</code>.</p>\n<table>\n<tr><th>crate</th><th>version</th><th>license</th>"
        "<th>repository</th><th>license files</th></tr>\n" + "\n".join(rows) + "\n</table>\n"
        + "".join(
            f'<h2 id="t{h}">Text {h}</h2>\n<pre>{html.escape(txt)}</pre>\n'
            for h, txt in sorted(texts_by_hash.items())
        )
        + "</body>\n</html>\n"
    ).encode()
    return out


def main():
    want = files()
    if "--check" in sys.argv:
        have = {str(f.relative_to(OUT)): f.read_bytes() for f in OUT.rglob("*") if f.is_file()} if OUT.exists() else {}
        if have != want:
            diff = sorted(set(have) ^ set(want)) + sorted(k for k in set(have) & set(want) if have[k] != want[k])
            print("licenses drifted from cargo metadata:", diff[:20])
            sys.exit(1)
        return
    if OUT.exists():
        for f in sorted(OUT.rglob("*"), reverse=True):
            f.unlink() if f.is_file() else f.rmdir()
    for rel, data in want.items():
        f = OUT / rel
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_bytes(data)
    print(f"{len(want)} files in {OUT.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
