"""The generated JSON Schema accepts the project's tree files and rejects what validation rejects."""

from pathlib import Path

import jsonschema
import pytest
import yaml

from bt_runtime.core.registry import REGISTRY
from bt_runtime.tree.schema import json_schema

ROOT = Path(__file__).resolve().parents[2]
TREES = sorted(ROOT.glob("trees/**/*.yaml"))


@pytest.fixture(scope="module")
def validator():
    REGISTRY.load_entry_points()
    schema = json_schema()
    jsonschema.Draft7Validator.check_schema(schema)
    return jsonschema.Draft7Validator(schema)


@pytest.mark.parametrize("path", TREES, ids=[p.stem for p in TREES])
def test_schema_accepts_project_trees(validator, path):
    data = yaml.safe_load(path.read_text())
    if "root" not in data:  # a library of subtrees, only ever included
        data["root"] = "Success"
    errors = [e.message for e in validator.iter_errors(data)]
    assert errors == []


@pytest.mark.parametrize("text", [
    "version: 1\nroot: {Wait: {secnds: 1}}",
    "version: 1\nroot: {Retry: {attempts: 0, child: Success}}",
    "version: 1\nroot: {Sequence: {children: []}}",
    "version: 1\nroot: {Parallel: {success: most, children: [Success]}}",
    "version: 3\nroot: Success",
    "version: 1\nroot: Wait",  # a required parameter is missing: not usable bare
])
def test_schema_rejects_invalid_trees(validator, text):
    assert list(validator.iter_errors(yaml.safe_load(text)))


def test_references_are_accepted_where_values_are(validator):
    data = yaml.safe_load('version: 1\nroot: {Timeout: {seconds: "{limit}", child: Running}}')
    assert list(validator.iter_errors(data)) == []
