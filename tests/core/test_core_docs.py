"""docs/nodes.md and docs/tree.schema.json are what `make docs` writes from the registry: regenerate them
when node types change.

Both are generated in a fresh process, as `make docs` does: in this one other tests have registered their
own node types (tests/core/core_test_nodes.py), which the docs rightly leave out."""

import json
import subprocess
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parents[2] / "docs"


def bt_runtime(*args: str) -> str:
    return subprocess.run([sys.executable, "-m", "bt_runtime", *args], capture_output=True, text=True,
                          check=True, timeout=60).stdout


def test_node_reference_in_docs_is_current():
    assert (DOCS / "nodes.md").read_text() == bt_runtime("nodes", "--format", "markdown"), \
        "docs/nodes.md is stale: run `make docs`"


def test_schema_in_docs_is_current(tmp_path):
    bt_runtime("schema", "--out", str(tmp_path / "schema.json"))
    assert json.loads((DOCS / "tree.schema.json").read_text()) == json.loads((tmp_path / "schema.json").read_text()), \
        "docs/tree.schema.json is stale: run `make docs`"
