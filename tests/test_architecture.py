"""The architecture's one-way imports, held by tests: tracking and eval never pull torch; only viewer/ uses rerun."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("module", ["mttjdt", "mttjdt.tracking", "mttjdt.eval", "mttjdt.data", "mttjdt.geometry",
                                    "mttjdt.model.postprocess", "mttjdt.cli"])
def test_light_modules_do_not_import_torch_or_rerun(module):
    code = (
        f"import sys, {module}\n"
        "bad = [m for m in ('torch', 'rerun') if m in sys.modules]\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"{module} imports {out.stdout.strip()}"


def test_only_viewer_imports_rerun():
    pattern = re.compile(r"^\s*(import rerun|from rerun)", re.M)
    offenders = [str(p.relative_to(ROOT)) for p in (ROOT / "mttjdt").rglob("*.py") if pattern.search(p.read_text())]
    assert offenders == []


def test_tracking_and_eval_sources_never_import_torch():
    pattern = re.compile(r"^\s*(import torch|from torch)", re.M)
    offenders = [
        str(p.relative_to(ROOT))
        for d in ("tracking", "eval")
        for p in (ROOT / "mttjdt" / d).rglob("*.py")
        if pattern.search(p.read_text())
    ]
    assert offenders == []


def _import_graph() -> dict[str, set[str]]:
    """``module -> the project modules it imports``, function-level imports included (read from the sources)."""
    import ast

    modules = {}
    for p in (ROOT / "mttjdt").rglob("*.py"):
        name = ".".join(p.relative_to(ROOT).with_suffix("").parts)
        modules[name[: -len(".__init__")] if name.endswith(".__init__") else name] = p
    graph = {}
    for name, path in modules.items():
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 0 and (node.module or "").startswith("mttjdt"):
                for alias in node.names:
                    full = f"{node.module}.{alias.name}"
                    deps.add(full if full in modules else node.module)
            elif isinstance(node, ast.Import):
                deps.update(a.name for a in node.names if a.name.startswith("mttjdt"))
        graph[name] = {d for d in deps if d in modules and d != name}
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan, iterative)."""
    index, low, stack, on_stack, out, counter = {}, {}, [], set(), [], [0]
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter[0]
                    counter[0] += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[v] = min(low[v], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    out.append(sorted(comp))
    return out


def test_cycle_finder_finds_a_planted_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_the_import_graph_has_no_cycles():
    """No import circle anywhere in the package, function-level imports included (the model's checkpoint file is
    read below both the backbone and the model builder: mttjdt.model.checkpoint_file)."""
    graph = _import_graph()
    assert _cycles(graph) == []
    assert "mttjdt.model.checkpoint_file" in graph["mttjdt.model.backbone"]


#: The package's layers, lowest first: a module may import its own layer and the ones below, never one above.
LAYERS = (
    ("errors", "config", "fileio", "geometry", "precision", "mttjdt"),
    ("data",),
    ("model", "losses"),
    ("tracking", "adapters"),
    ("eval",),
    ("infer",),
    ("deploy",),
    ("train",),
    ("bench",),
    ("gpu",),
    ("studies",),
    ("cli", "__main__"),
)


def _layer_of(module: str) -> int:
    parts = module.split(".")
    top = parts[1] if len(parts) > 1 else "mttjdt"
    for i, names in enumerate(LAYERS):
        if top in names:
            return i
    raise AssertionError(f"{module}: in no layer of LAYERS (add its package there)")


def test_no_module_imports_a_layer_above_its_own():
    upward = sorted(f"{a} -> {d}" for a, deps in _import_graph().items() for d in deps if _layer_of(d) > _layer_of(a))
    assert upward == []


def test_every_package_says_what_it_holds_and_may_import():
    for init in sorted((ROOT / "mttjdt").glob("*/__init__.py")):
        doc = __import__("ast").get_docstring(__import__("ast").parse(init.read_text())) or ""
        assert len(doc.splitlines()) >= 2, f"{init.relative_to(ROOT)}: a docstring that says what it holds"
