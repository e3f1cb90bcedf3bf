"""Every bad file of tests/core/bad is rejected with exactly the problems its `# expect:` lines list."""

import re
from pathlib import Path

import pytest

from bt_runtime import TreeError, read_tree

BAD = sorted((Path(__file__).parent / "bad").glob("*.yaml"))
EXPECT = re.compile(r"^# expect: (\d+):(\d+) (.*)$")


def expectations(path: Path) -> list[tuple[int, int, str]]:
    out = []
    for line in path.read_text().splitlines():
        m = EXPECT.match(line)
        if m:
            out.append((int(m.group(1)), int(m.group(2)), m.group(3)))
    return out


@pytest.mark.parametrize("path", BAD, ids=[p.stem for p in BAD])
def test_bad_file_reports_each_problem_at_its_line_and_column(path):
    expected = expectations(path)
    assert expected, f"{path.name} has no '# expect:' lines"
    with pytest.raises(TreeError) as info:
        read_tree(path)
    problems = info.value.problems
    assert len(problems) == len(expected), "\n".join(problems)
    for line, col, fragment in expected:
        prefix = f"{path}:{line}:{col}: "
        assert any(p.startswith(prefix) and fragment in p for p in problems), \
            f"expected {prefix}{fragment}\ngot:\n" + "\n".join(problems)


def test_problems_from_included_files_name_that_file(tmp_path):
    (tmp_path / "lib.yaml").write_text("version: 1\nsubtrees:\n  s:\n    root: {Wiat: {seconds: 1}}\n")
    main = tmp_path / "main.yaml"
    main.write_text("version: 1\ninclude: [lib.yaml]\nroot: {SubTree: {ref: s}}\n")
    with pytest.raises(TreeError) as info:
        read_tree(main)
    assert info.value.problems == [f"{tmp_path / 'lib.yaml'}:4:12: unknown node type 'Wiat' (did you mean 'Wait'?)"]


def test_a_valid_file_has_no_problems(tmp_path):
    path = tmp_path / "ok.yaml"
    path.write_text("version: 1\nroot: {Sequence: {children: [Success, {Wait: {seconds: 0}}]}}\n")
    doc = read_tree(path)
    assert doc.name == "ok" and doc.root.type == "Sequence" and len(doc.root.children) == 2
