#!/usr/bin/env python3
"""Fails when a crate's modules import each other in a circle.

Reads every `crate::a::b` and `super::x` path outside comments and test modules of each
crate under crates/ and python/src, builds the module graph and reports its strongly
connected components with more than one module. Usage: python3 scripts/check_cycles.py [ROOT]
"""
import pathlib
import re
import sys


def modules(src):
    mods = {}
    for f in src.rglob("*.rs"):
        parts = [p for p in f.relative_to(src).with_suffix("").parts if p not in ("mod", "lib", "main")]
        text = f.read_text()
        text = re.sub(r"(?s)#\[cfg\(test\)\]\s*mod \w+.*", "", text)
        text = re.sub(r"(?m)^\s*//.*$", "", text)
        mods["::".join(parts) or "crate"] = text
    return mods


def edges_of(mods):
    names = set(mods)
    edges = {m: set() for m in mods}
    for m, text in mods.items():
        for hit in re.findall(r"crate::([a-z_][a-z0-9_]*(?:::[a-z_][a-z0-9_]*)*)", text):
            segs = hit.split("::")
            for k in range(len(segs), 0, -1):
                cand = "::".join(segs[:k])
                if cand in names:
                    # A module may use its own parents and children freely.
                    if cand != m and not m.startswith(cand + "::") and not cand.startswith(m + "::"):
                        edges[m].add(cand)
                    break
        if "::" in m:
            base = m.rsplit("::", 1)[0]
            for hit in re.findall(r"super::([a-z_][a-z0-9_]*)", text):
                cand = base + "::" + hit
                if cand in names and cand != m:
                    edges[m].add(cand)
    return edges


def cycles(edges):
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def main():
    root = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else ".")
    bad = False
    for src in sorted(root.glob("crates/*/src")) + [root / "python/src"]:
        if not src.is_dir():
            continue
        found = cycles(edges_of(modules(src)))
        for comp in found:
            bad = True
            print(f"{src}: modules import each other in a circle: {' <-> '.join(comp)}")
    if bad:
        sys.exit(1)
    print("no import circles between modules")


if __name__ == "__main__":
    main()
