"""pytest puts tests/ on sys.path (rootdir conftest), where tests/skills would shadow the editable-installed
`skills` package as a namespace package; putting the repository root first makes `import skills` find the
real one. (A `pythonpath = ["."]` pytest setting in pyproject.toml would make this unnecessary.)"""

import sys
from pathlib import Path

ROOT = str(Path(__file__).resolve().parents[2])
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)
