"""Package-wide rules: relative imports inside flexvehicle (the FMUs bundle a renamed copy)."""

import ast
from pathlib import Path

import flexvehicle

PACKAGE_DIR = Path(flexvehicle.__file__).parent


def absolute_imports():
    """(file:line, top-level module) of every absolute import in the package."""
    for path in sorted(PACKAGE_DIR.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module or ""]
            else:
                continue
            for name in names:
                yield f"{path.relative_to(PACKAGE_DIR)}:{node.lineno}", name.split(".")[0]


def test_flexvehicle_imports_itself_only_relatively():
    assert [where for where, top in absolute_imports() if top == "flexvehicle"] == []


def test_no_fmi_code_in_flexvehicle():
    fmi_modules = {"pythonfmu", "fmpy", "libcosimpy", "flexcosim"}
    assert [where for where, top in absolute_imports() if top in fmi_modules] == []
