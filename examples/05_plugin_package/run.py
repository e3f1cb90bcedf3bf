"""Lesson 5: node types from a package of your own, used by a tree through the command line.

`cell_extras/nodes.py` registers `IsNear`; the tree names the module in `plugins:`, so `bt-runtime run`
imports it (a plugin is code: `bt-runtime validate` imports it only with `--allow-plugins`). Installed
with `pip install -e examples/05_plugin_package`, the package's `bt_runtime.nodes` entry point registers
it for every tree instead. Here the folder is put on the import path, which is what installing does.
Run it: `python examples/05_plugin_package/run.py`.
"""

import sys
from pathlib import Path

from bt_runtime.cli.main import main

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
raise SystemExit(main(["run", str(HERE / "tree.yaml"), "--robot", "none"]))
