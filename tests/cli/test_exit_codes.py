"""Exit statuses have one home, scenecompiler/util/errors.py (EXIT_OK, EXIT_FAIL, EXIT_BAD_INPUT,
EXIT_INTERNAL, EXIT_INTERRUPTED): the CLI and its subcommands return those names, never a number."""
from __future__ import annotations

import ast
import glob
import os

from helpers.paths import ROOT

SOURCES = sorted(glob.glob(os.path.join(ROOT, "scenecompiler", "commands", "*.py"))) + [
    os.path.join(ROOT, "scenecompiler", "cli.py")]


def _int_literals(node: ast.AST) -> list[int]:
    """The integer constants an exit value is built from (``1 if x else 0``, ``max(a, 1)``, ``n or 0``)."""
    if isinstance(node, ast.Constant) and type(node.value) is int:
        return [node.value]
    if isinstance(node, ast.IfExp):
        return _int_literals(node.body) + _int_literals(node.orelse)
    if isinstance(node, ast.BoolOp):
        return [v for x in node.values for v in _int_literals(x)]
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in ("max", "min", "int"):
        return [v for x in node.args for v in _int_literals(x)]
    return []


def _exit_values(tree: ast.AST):
    """(line, value expression) of each return of an int-returning function and each SystemExit / sys.exit."""
    for fn in ast.walk(tree):
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)) and ast.unparse(fn.returns or ast.Constant(None)) == "int":
            for node in ast.walk(fn):
                if isinstance(node, ast.Return) and node.value is not None:
                    yield node.lineno, node.value
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and ast.unparse(node.func) in ("SystemExit", "sys.exit") and node.args:
            yield node.lineno, node.args[0]


def test_the_cli_returns_the_exit_names_of_util_errors_never_a_number():
    found = []
    for path in SOURCES:
        tree = ast.parse(open(path, encoding="utf-8").read())
        for line, value in _exit_values(tree):
            if _int_literals(value):
                found.append(f"{os.path.relpath(path, ROOT)}:{line}: {ast.unparse(value)}")
    assert len(SOURCES) > 5
    assert not found, "exit statuses written as numbers (use scenecompiler.util.errors.EXIT_*): " + "; ".join(found)


def test_the_exit_names_have_the_documented_values():
    from scenecompiler.util import errors

    assert (errors.EXIT_OK, errors.EXIT_FAIL, errors.EXIT_BAD_INPUT, errors.EXIT_INTERNAL,
            errors.EXIT_INTERRUPTED) == (0, 1, 2, 3, 130)
