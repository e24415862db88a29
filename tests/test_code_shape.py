"""``bench/code_shape.py`` on a small made-up checkout: it finds an import cycle closed by a lazy
import, leaves acyclic imports alone, and measures modules and functions (data tables aside)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

FILES = {
    "sim/__init__.py": "",
    "sim/a.py": "from sim import b\n",
    "sim/b.py": "def later():\n    from sim import a  # lazy: still a cycle\n\n    return a\n",
    "sim/c.py": "from sim import a\n",
    "policies/__init__.py": "",
    "app/__init__.py": "",
    "app/big.py": "def long():\n" + "    x = 1\n" * 90 + "    return x\n",
    "app/table.py": "def table():\n    return {\n" + "".join(f"        {i}: {i},\n" for i in range(120)) + "    }\n",
}


def test_code_shape_finds_the_lazy_cycle_and_the_long_function_but_not_the_table(tmp_path):
    for name, text in FILES.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    run = [sys.executable, "-m", "bench.code_shape", "--root", str(tmp_path)]
    out = subprocess.run(run, cwd=REPO, capture_output=True, text=True, check=True, timeout=120).stdout
    lines = out.splitlines()
    assert lines[0].endswith("import cycles among sim, policies, app modules: 1"), out
    assert lines[1].strip() == "sim.a <-> sim.b", out  # sim.c imports into the cycle without closing one
    assert "app/table.py" in out and "(0 over 450 lines)" in out
    functions = lines[lines.index(next(x for x in lines if x.startswith("longest"))) :]
    assert "(1 over 80 lines, data tables aside)" in functions[0]
    assert functions[1].split() == ["92", "app/big.py:1", "long"]
    assert not any("app/table.py" in x for x in functions), out
