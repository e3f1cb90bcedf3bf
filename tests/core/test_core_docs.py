"""docs/nodes.md and docs/tree.schema.json are what `make docs` writes from the registry: regenerate them
when node types change."""

import json
from pathlib import Path

from bt_runtime.registry import REGISTRY
from bt_runtime.schema import json_schema, node_reference

DOCS = Path(__file__).resolve().parents[2] / "docs"


def test_node_reference_in_docs_is_current():
    REGISTRY.load_entry_points()
    assert (DOCS / "nodes.md").read_text() == node_reference(markdown=True), "docs/nodes.md is stale: run `make docs`"


def test_schema_in_docs_is_current():
    REGISTRY.load_entry_points()
    assert json.loads((DOCS / "tree.schema.json").read_text()) == json_schema(), \
        "docs/tree.schema.json is stale: run `make docs`"
