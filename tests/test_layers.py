"""The experiments' modules import one way — ``store`` ← ``chunks`` ← ``base`` ← the sections — with no import
inside a function to hide a cycle, and no module of ``amrls`` imports another's private name (docs/contributing.md,
"The layers")."""

import ast
from pathlib import Path

import amrls
from amrls.experiments import SECTIONS

PACKAGE = Path(amrls.__file__).parent
LOWER_FIRST = ("amrls.experiments.store", "amrls.experiments.chunks", "amrls.experiments.base")


def imported(module: str) -> list[tuple[str, tuple[str, ...]]]:
    """``(module, names)`` of every import in ``module``'s source, at any depth (inside functions too)."""
    tree = ast.parse((PACKAGE.parent / (module.replace(".", "/") + ".py")).read_text(encoding="utf-8"))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(alias.name, ()) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            found.append((node.module, tuple(alias.name for alias in node.names)))
    return found


def test_store_chunks_and_base_import_nothing_above_them():
    sections = {section.__name__ for section in SECTIONS}
    for k, module in enumerate(LOWER_FIRST):
        above = set(LOWER_FIRST[k + 1:]) | sections | {"amrls.experiments"}
        above_names = {m.rsplit(".", 1)[1] for m in above}
        wrong = [name for name, names in imported(module)
                 if name in above or (name == "amrls.experiments" and set(names) & above_names)]
        assert wrong == [], f"{module} imports {wrong}, above it"


def test_no_module_imports_a_private_name_of_another():
    offenders = []
    for path in sorted(PACKAGE.rglob("*.py")):
        module = ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        for source, names in imported(module):
            private = [n for n in names if n.startswith("_") and not n.startswith("__")]
            if source.startswith("amrls") and source != module and private:
                offenders.append(f"{module} imports {', '.join(private)} from {source}")
    assert offenders == KNOWN


# Private imports in files other branches rewrite at the time of writing (issue 26); the lead empties this list.
KNOWN = []
