"""The package's layers (issue 14): who may import whom, and no import cycles."""
from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parent.parent / "draco_cli"


def _module(path: Path) -> str:
    parts = path.relative_to(PKG.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(top_level_only: bool = False) -> dict[str, set[str]]:
    """{module: the draco_cli modules it imports} (relative imports resolved; with
    top_level_only, only imports at module level, which are the ones that can cycle)."""
    graph = {}
    for path in PKG.rglob("*.py"):
        name = _module(path)
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        tree = ast.parse(path.read_text())
        nodes = tree.body if top_level_only else list(ast.walk(tree))
        found = set()
        for node in nodes:
            if isinstance(node, ast.Import):
                found |= {a.name for a in node.names if a.name.startswith("draco_cli")}
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[:len(package.split(".")) - node.level + 1]
                    mod = ".".join(base + ([node.module] if node.module else []))
                else:
                    mod = node.module or ""
                if not mod.startswith("draco_cli"):
                    continue
                found.add(mod)
                # "from . import x" names submodules.
                found |= {f"{mod}.{a.name}" for a in node.names
                          if (PKG.parent / f"{mod}.{a.name}".replace(".", "/")).with_suffix(
                              ".py").is_file()}
        graph[name] = found - {name}
    return graph


def _under(module: str, *prefixes: str) -> bool:
    return any(module == p or module.startswith(p + ".") for p in prefixes)


def test_geometry_imports_only_the_base():
    allowed = ("draco_cli.geometry", "draco_cli.conventions", "draco_cli.errors")
    for mod, deps in imports().items():
        if _under(mod, "draco_cli.geometry"):
            assert all(_under(d, *allowed) for d in deps), (mod, deps)


def test_training_and_the_renderer_import_no_evaluation_runtime_or_cli():
    higher = ("draco_cli.evaluate", "draco_cli.report", "draco_cli.runtime",
              "draco_cli.pipeline", "draco_cli.cli")
    for mod, deps in imports().items():
        if _under(mod, "draco_cli.train", "draco_cli.synth"):
            bad = {d for d in deps if _under(d, *higher)}
            assert not bad, (mod, bad)


def test_only_the_cli_imports_the_cli():
    for mod, deps in imports().items():
        if not _under(mod, "draco_cli.cli") and mod != "draco_cli.__main__":
            assert not {d for d in deps if _under(d, "draco_cli.cli")}, mod


def test_no_import_cycles():
    graph = imports(top_level_only=True)
    state: dict[str, int] = {}

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for d in graph.get(m, ()):
            if state.get(d) == 1:
                raise AssertionError("import cycle: " + " -> ".join(path + [m, d]))
            if d in graph and not state.get(d):
                visit(d, path + [m])
        state[m] = 2

    for m in graph:
        if not state.get(m):
            visit(m, [])


def test_the_checker_sees_a_violation(tmp_path, monkeypatch):
    """A geometry module importing the runtime is found (the rule above can fail)."""
    bad = PKG / "geometry" / "camera.py"
    src = bad.read_text()
    monkeypatch.setattr(Path, "read_text", lambda self, *a, **k: (
        src + "\nfrom ..runtime import Model\n") if self == bad else Path.read_bytes(self).decode())
    assert "draco_cli.runtime" in imports()["draco_cli.geometry.camera"]


def test_cli_commands_only_parse_call_and_print():
    """Each command function is at most 40 lines of body (the work is in the library)."""
    long = []
    for path in (PKG / "cli").glob("*.py"):
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.FunctionDef) and not node.name.startswith("_"):
                lines = node.end_lineno - node.body[0].lineno + 1
                if lines > 40:
                    long.append(f"{path.name}:{node.name} {lines}")
    assert not long, long
