"""The import graph of envs/, flow/ and render/ is acyclic without tricks: render/ imports neither of the others, and
none of the three imports a flowrl module inside a function (a lazy import that would hide a cycle)."""

import ast
from pathlib import Path

import flowrl

PACKAGE = Path(flowrl.__file__).parent
LAYERS = ("envs", "flow", "render")
JUSTIFIED_LAZY = {("envs/_base.py", "flowrl.envs")}
"""(module, what it imports in a function) that stay: the raster check's error message lists the registry's 2D
tasks, and the registry (flowrl/envs/__init__.py) imports every task module, hence _base.py."""


def flowrl_imports(tree: ast.AST) -> list[tuple[ast.AST, str]]:
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("flowrl"):
            found.append((node, node.module))
        elif isinstance(node, ast.Import):
            found += [(node, alias.name) for alias in node.names if alias.name.startswith("flowrl")]
    return found


def modules(layer: str) -> list[Path]:
    return sorted((PACKAGE / layer).rglob("*.py"))


def test_render_imports_neither_envs_nor_flow():
    offending = [f"{path.relative_to(PACKAGE)}: {name}" for path in modules("render")
                 for _, name in flowrl_imports(ast.parse(path.read_text()))
                 if name.startswith(("flowrl.envs", "flowrl.flow"))]
    assert not offending


def test_no_function_local_imports_of_flowrl_modules():
    lazy = set()
    for layer in LAYERS:
        for path in modules(layer):
            for function in ast.walk(ast.parse(path.read_text())):
                if isinstance(function, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    lazy |= {(str(path.relative_to(PACKAGE)), name) for _, name in flowrl_imports(function)}
    assert lazy == JUSTIFIED_LAZY
