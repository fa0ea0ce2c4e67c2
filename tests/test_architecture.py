"""The layout of docs/architecture.md, checked: modules under 500 lines, no import cycle (counting
imports inside functions), and imports that follow the flow USD -> scene model -> Mitsuba scene /
reference -> render -> compare -> report, never backwards."""
from __future__ import annotations

import ast
import os

from helpers.paths import ROOT

PACKAGES = ("scenecompiler", "phong_plugin")
MAX_LINES = 500

#: the stage of each part of the tree, in the order data flows; a module may import its own stage
#: and earlier ones.  The longest prefix decides.
STAGES = {
    "scenecompiler.util": 0,
    "scenecompiler.model": 1,
    "scenecompiler.ies": 1,
    "scenecompiler.usd": 2,
    "scenecompiler.load": 2,
    "phong_plugin": 3,
    "scenecompiler.mitsuba": 4,
    "scenecompiler.reference": 4,
    "scenecompiler.arbiter": 5,       # a third opinion of a validation (docs/arbiter.md)
    "scenecompiler.validation": 5,
    "scenecompiler.report": 6,
    "scenecompiler.validation.pipeline": 7,
    "scenecompiler.peers": 7,
    "scenecompiler.options": 7,       # the user's options checked, for the API and the CLI
    "scenecompiler.runs": 8,
    "scenecompiler.runs.batch": 0,    # a generic job runner: it knows nothing of validation
    "scenecompiler.hardcases": 8,
    "scenecompiler.bench": 9,
    "scenecompiler.api": 10,
    "scenecompiler.commands": 11,
    "scenecompiler.cli": 12,
    "scenecompiler.__main__": 13,
    "scenecompiler": 0,   # the package's own __init__ (its version)
}
#: stages that must never see each other, whatever their order: the reference is independent of
#: the renderer (docs/model.md, "the reference never imports the plugins")
APART = (("scenecompiler.reference", "phong_plugin"), ("scenecompiler.reference", "scenecompiler.mitsuba"),
         ("scenecompiler.mitsuba", "scenecompiler.reference"), ("scenecompiler.arbiter", "phong_plugin"),
         ("scenecompiler.arbiter", "scenecompiler.mitsuba"), ("scenecompiler.arbiter", "scenecompiler.reference"))


def modules() -> dict[str, str]:
    out = {}
    for top in PACKAGES:
        for d, _, files in os.walk(os.path.join(ROOT, top)):
            for f in files:
                if f.endswith(".py"):
                    rel = os.path.relpath(os.path.join(d, f), ROOT)[:-3].replace(os.sep, ".")
                    out[rel[:-9] if rel.endswith(".__init__") else rel] = os.path.join(d, f)
    return out


def imports(mod: str, path: str, known: set[str]) -> set[str]:
    """Every module of ours that ``mod`` imports, at module level or inside a function."""
    tree = ast.parse(open(path, encoding="utf-8").read())
    pkg = mod if path.endswith("__init__.py") else mod.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")[:len(pkg.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            # ``from pkg import module`` imports the module (and runs pkg's __init__, which is not a
            # dependency of the module on its package's re-exports)
            names = [f"{target}.{a.name}" if f"{target}.{a.name}" in known else target for a in node.names]
        else:
            continue
        for n in names:
            while n and n not in known:
                n = n.rpartition(".")[0]
            if n and n != mod:
                found.add(n)
    return found


def stage(mod: str) -> int:
    best = max((k for k in STAGES if mod == k or mod.startswith(k + ".")), key=len)
    return STAGES[best]


def graph() -> dict[str, set[str]]:
    mods = modules()
    known = set(mods)
    return {m: imports(m, p, known) - {"scenecompiler"} for m, p in mods.items()}


def test_no_module_over_500_lines():
    long = {m: n for m, p in modules().items() if (n := sum(1 for _ in open(p, encoding="utf-8"))) > MAX_LINES}
    assert not long, f"modules over {MAX_LINES} lines: {long}"


def test_no_import_cycle_even_inside_functions():
    g = graph()
    index, low, stack, on, cycles = {}, {}, [], set(), []

    def visit(v):  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in g.get(v, ()):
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
                cycles.append(sorted(comp))

    for v in g:
        if v not in index:
            visit(v)
    assert not cycles, f"import cycles: {cycles}"


def test_imports_follow_the_flow():
    g = graph()
    backwards = sorted(f"{m} -> {t}" for m, ts in g.items() for t in ts
                       if stage(t) > stage(m) and not t.startswith(m + "."))
    assert not backwards, "imports against the flow of docs/architecture.md:\n" + "\n".join(backwards)


def test_the_reference_and_the_renderer_stay_apart():
    g = graph()
    bad = sorted(f"{m} -> {t}" for m, ts in g.items() for t in ts for a, b in APART
                 if (m == a or m.startswith(a + ".")) and (t == b or t.startswith(b + ".")))
    assert not bad, "\n".join(bad)


def test_the_checker_sees_function_level_imports(tmp_path):
    """The check itself: an import inside a function counts."""
    p = tmp_path / "m.py"
    p.write_text("def f():\n    from scenecompiler.model import Scene\n")
    assert imports("scenecompiler.x", str(p), {"scenecompiler.model", "scenecompiler.x"}) == {"scenecompiler.model"}


def test_the_judges_load_no_renderer():
    """Importing the float64 reference and the arbiter loads neither Mitsuba nor Dr.Jit, even transitively
    (the graph above sees direct imports only; a re-export can pull a renderer module in)."""
    import subprocess
    import sys
    code = ("import sys, scenecompiler.reference.image, scenecompiler.arbiter\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('mitsuba', 'drjit', 'phong_plugin')"
            " or m.startswith('scenecompiler.mitsuba')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert out.stdout.strip() == "[]", out.stdout
