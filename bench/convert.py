"""BT.CPP 4 XML both ways, counted: every tree in trees/ converted YAML -> XML -> YAML and compared as
the tests compare it (tests/interop/test_interop_xml.py's `canonical`, with its includes converted
beside it), and the XML files of
tests/interop/xml/ read: those at the top must load (but a file another includes, which is read through
it), those in refused/ must be refused with a message naming where the element is (`FILE:LINE:COL: ...`).

Prints the counts, the failures by name, and the median time of one conversion each way.
"""

from __future__ import annotations

import re
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from bt_runtime.interop.convert import convert, converted_includes  # noqa: E402
from bt_runtime.tree.treefile import read_tree  # noqa: E402
from bt_runtime.util.errors import TreeError, UserError  # noqa: E402
from tests.interop.test_interop_xml import canonical  # noqa: E402

XML = ROOT / "tests" / "interop" / "xml"


def round_trips(tmp: Path) -> tuple[list[str], list[str], list[float], list[float]]:
    """The trees that came back the same and those that did not (with why); seconds per conversion."""
    same, different, to_xml, to_yaml = [], [], [], []
    for path in sorted((ROOT / "trees").rglob("*.yaml")):  # trees/examples/ too
        try:
            original = read_tree(path)
            t0 = time.perf_counter()
            xml = convert(original, "xml")
            to_xml.append(time.perf_counter() - t0)
            xml_path = write(tmp / "xml" / f"{path.stem}.xml", xml, original)
            from_xml = read_tree(xml_path)
            t0 = time.perf_counter()
            yaml = convert(from_xml, "yaml")
            to_yaml.append(time.perf_counter() - t0)
            again = read_tree(write(tmp / "yaml" / f"{path.stem}.yaml", yaml, from_xml))
        except (TreeError, UserError) as exc:
            different.append(f"{path.name}: {exc}")
            continue
        names = set(original.subtrees)  # an included XML file's own tree is a subtree too (as in BT.CPP)
        (same if canonical(again, names) == canonical(original) else different).append(path.name)
    return same, different, to_xml, to_yaml


def write(out: Path, text: str, doc) -> Path:
    """The converted file and its converted includes (`convert --with-includes`), written; its path."""
    for place, included in [*converted_includes(doc, out.suffix[1:], out, read_tree), (out, text)]:
        place.parent.mkdir(parents=True, exist_ok=True)
        place.write_text(included)
    return out


def reads(paths: list[Path]) -> tuple[list[str], list[str]]:
    """The files that loaded, and those refused (each with its message)."""
    loaded, refused = [], []
    for path in paths:
        try:
            read_tree(path)
            loaded.append(path.name)
        except (TreeError, UserError) as exc:
            refused.append(f"{path.name}: {str(exc).splitlines()[0]}")
    return loaded, refused


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        same, different, to_xml, to_yaml = round_trips(Path(tmp))
    tops = sorted(XML.glob("*.xml"))
    included = {name for path in tops for name in re.findall(r'<include\s+path="([^"]+)"', path.read_text())}
    loaded, wrongly_refused = reads([path for path in tops if path.name not in included])
    wrongly_loaded, refused = reads(sorted((XML / "refused").glob("*.xml")))
    unnamed = [r for r in refused if not re.search(r"\.xml:\d+:\d+: ", r)]   # a refusal must say where
    print(f"trees/: {len(same)} of {len(same) + len(different)} trees the same after YAML -> XML -> YAML; "
          f"one conversion to XML {statistics.median(to_xml) * 1e3:.1f} ms, back to YAML "
          f"{statistics.median(to_yaml) * 1e3:.1f} ms (medians)")
    print(f"tests/interop/xml/: {len(loaded)} of {len(loaded) + len(wrongly_refused)} files loaded "
          f"({len(included)} more included by them); "
          f"refused/: {len(refused)} of {len(refused) + len(wrongly_loaded)} refused, "
          f"{len(refused) - len(unnamed)} naming the element")
    for line in different + wrongly_refused + [f"{name}: loaded" for name in wrongly_loaded] + unnamed:
        print(f"  not as expected: {line}")
    return 1 if different or wrongly_refused or wrongly_loaded or unnamed else 0


if __name__ == "__main__":
    sys.exit(main())
