"""hardware/ imports nothing of ours but hardware itself (ARCHITECTURE.md, rooms)."""

from __future__ import annotations

import ast
from pathlib import Path

import hardware

OTHER_ROOMS = {"coralguide", "sitl", "mission", "logs"}


def test_hardware_modules_import_no_other_room() -> None:
    files = sorted(Path(hardware.__file__).parent.glob("*.py"))
    assert len(files) >= 6
    for path in files:
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = []
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            for name in names:
                assert name.split(".")[0] not in OTHER_ROOMS, f"{path.name} imports {name}"
