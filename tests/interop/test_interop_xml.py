"""BT.CPP 4 XML both ways: every tree in trees/ survives YAML -> XML -> YAML, BT.CPP's node set and XML
features load with their semantics, and what cannot be expressed is refused naming the element."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml
from py_trees.common import Status

from bt_runtime import Runner, load_tree
from bt_runtime.cli.main import main
from bt_runtime.core.registry import CHILD_TYPES, REGISTRY, Param, Registry, register_node
from bt_runtime.interop.convert import convert, includes, own_part, tree_data
from bt_runtime.observe.recorder import describe
from bt_runtime.tree import btcpp_map as bmap
from bt_runtime.tree.btcpp_values import decode
from bt_runtime.tree.loader import build_tree
from bt_runtime.tree.treefile import read_tree
from bt_runtime.util.errors import TreeError, UserError

ROOT = Path(__file__).resolve().parents[2]
TREES = sorted((ROOT / "trees").rglob("*.yaml"))
XML = Path(__file__).parent / "xml"
UPSTREAM = XML / "btcpp_upstream"


def converted(path: Path, to: str, folder: Path, base: Path | None = None) -> Path:
    """`bt-runtime convert PATH --to TO --out FOLDER/NAME --with-includes`, as the CLI writes it; given
    `base` (the folder of the trees PATH includes from above its own), at PATH's place below `base`, with
    `--include-dir BASE`."""
    name = path.relative_to(base) if base else Path(path.name)
    out = folder / name.with_suffix(".xml" if to == "xml" else ".yaml")
    out.parent.mkdir(parents=True, exist_ok=True)
    extra = ["--include-dir", str(base)] if base else []
    # an include above PATH's folder is converted on its own, as convert's note says
    above = [inc for inc in includes(read_tree(path, include_dirs=[base] if base else [])) if inc.startswith("..")]
    for inc in above:
        converted((path.parent / inc).resolve(), to, folder, base)
    assert main(["convert", str(path), "--to", to, "--out", str(out), *extra,
                 *([] if above else ["--with-includes"])]) == 0
    return out


def file_data(doc):
    """What a tree file holds itself: the tree data of its root, its own subtrees, includes (without their
    suffix: the converted file includes the converted files), blackboard, poses and expect; descriptions
    without the folding whitespace."""
    data = tree_data(own_part(doc), [str(Path(p).with_suffix("")) for p in includes(doc)])
    data["description"] = " ".join(data.get("description", "").split())
    for body in data.get("subtrees", {}).values():
        body["description"] = " ".join(body.get("description", "").split())
    return data


def canonical(doc, subtrees=None):
    """What a tree means: node types (a memoryless Sequence is a ReactiveSequence), names, parameters with
    their defaults filled in, a Switch's case labels, subtrees with their ports (those named, if given:
    an included XML file's own main tree is a subtree too, as in BT.CPP), the named poses as written;
    descriptions without the folding whitespace."""
    def node(decl):
        params = {name: decl.params.get(name, p.default if p.has_default else None)
                  for name, p in decl.spec.params.items() if p.type not in CHILD_TYPES and name != "name"}
        kind = decl.type
        if kind == "Sequence" and params["memory"] is False:
            kind, params = "ReactiveSequence", {}
        labels = {k: list(v) for k, v in decl.branches.items() if isinstance(v, dict)}
        return (kind, decl.name, params, labels, dict(decl.args), [node(c) for c in decl.children])

    return {"name": doc.name, "description": " ".join(doc.description.split()),
            "blackboard": doc.blackboard, "plugins": doc.plugins, "root": node(doc.root),
            "poses": {name: pose.written for name, pose in doc.poses.items()},
            "subtrees": {name: (" ".join(d.description.split()), node(d.root),
                                {p.name: (p.required, p.default, p.choices) for p in d.ports.values()
                                 if p.required or p.default is not None})
                         for name, d in doc.subtrees.items() if subtrees is None or name in subtrees}}


def built(doc_path, base: Path | None = None):
    nodes, table = describe(build_tree(read_tree(doc_path, include_dirs=[base] if base else [])).root)
    return [(type(n).__name__, row["name"], row["parent"]) for n, row in zip(nodes, table, strict=True)]


@pytest.mark.parametrize("path", TREES, ids=lambda p: p.name)
def test_every_tree_survives_yaml_xml_yaml(path, tmp_path):
    """The file's own data comes back as it was (root, its subtrees, includes, blackboard, poses, expect),
    and the tree with its includes means and builds the same."""
    base = ROOT / "trees"   # trees/examples include the shared subtrees from there
    original = read_tree(path, include_dirs=[base])
    xml_path = converted(path, "xml", tmp_path / "xml", base)
    from_xml = read_tree(xml_path, include_dirs=[tmp_path / "xml"])
    yaml_path = converted(xml_path, "yaml", tmp_path / "yaml", tmp_path / "xml")
    again = read_tree(yaml_path, include_dirs=[tmp_path / "yaml"])
    assert file_data(again) == file_data(from_xml) == file_data(original)
    assert includes(from_xml) == [str(Path(p).with_suffix(".xml")) for p in includes(original)]
    assert includes(again) == includes(original)
    names = set(original.subtrees)
    assert canonical(from_xml, names) == canonical(original) == canonical(again, names)
    assert built(xml_path, tmp_path / "xml") == built(path, base) == built(yaml_path, tmp_path / "yaml")


def test_a_round_trip_keeps_the_tree_short_with_its_includes_and_checks(tmp_path):
    path = ROOT / "trees" / "pick_and_place.yaml"
    xml_path = converted(path, "xml", tmp_path)
    text = xml_path.read_text()
    root = ET.fromstring(text)
    assert [i.attrib for i in root.findall("include")] == [{"path": "common.xml"}, {"path": "checks.xml"}]
    assert [bt.get("ID") for bt in root.findall("BehaviorTree")] == ["pick_and_place"]  # nothing inlined
    metadata = {k: v for m in root.iter("Metadata") for k, v in m.attrib.items()}
    assert decode(metadata["expect"]) == read_tree(path).expect_data  # the success checks, as BT.CPP metadata
    assert {m.get("ID") for m in root.find("TreeNodesModel")} == {"pick_and_place"}  # no unused node models
    yaml_path = converted(xml_path, "yaml", tmp_path / "back")
    lines = len(path.read_text().splitlines())
    assert len(text.splitlines()) <= lines + 5 and len(yaml_path.read_text().splitlines()) <= lines + 5
    assert sorted(p.name for p in tmp_path.glob("*.xml")) == ["checks.xml", "common.xml", "pick_and_place.xml"]


def test_convert_names_the_includes_it_does_not_write(tmp_path, capsys):
    path = ROOT / "trees" / "pour_drink.yaml"
    assert main(["convert", str(path), "--to", "xml", "--out", str(tmp_path / "p.xml")]) == 0
    assert "includes common.yaml: what is written includes common.xml; --with-includes" in capsys.readouterr().err
    assert not (tmp_path / "common.xml").exists()
    assert main(["convert", str(path), "--to", "xml", "--with-includes"]) == 2  # where to? --out is needed
    assert "give --out" in capsys.readouterr().err


def test_with_includes_overwrites_no_other_file(tmp_path, capsys):
    (tmp_path / "common.xml").write_text("mine\n")
    path = ROOT / "trees" / "pour_drink.yaml"
    assert main(["convert", str(path), "--to", "xml", "--out", str(tmp_path / "p.xml"), "--with-includes"]) == 2
    assert f"would overwrite {tmp_path / 'common.xml'}, which holds something else" in capsys.readouterr().err
    assert (tmp_path / "common.xml").read_text() == "mine\n" and not (tmp_path / "p.xml").exists()
    (tmp_path / "common.xml").unlink()
    converted(path, "xml", tmp_path)
    converted(path, "xml", tmp_path)  # the same conversion again: the same files, rewritten


def test_xml_of_a_tree_is_bt_cpp_4_with_node_models(tmp_path):
    root = ET.parse(converted(ROOT / "trees" / "pour_drink.yaml", "xml", tmp_path)).getroot()
    assert root.attrib == {"BTCPP_format": "4", "main_tree_to_execute": "pour_drink"}
    models = root.find("TreeNodesModel")
    main_ports = {p.attrib["name"]: p.attrib["default"] for p in models.findall("SubTree[@ID='pour_drink']/inout_port")}
    assert main_ports["tilt"] == "80"  # the initial blackboard
    common = ET.parse(tmp_path / "common.xml").getroot()
    trees = {bt.attrib["ID"] for bt in common.findall("BehaviorTree")}
    assert {"common", "PICK", "POUR_DRINK", "HOME"} <= trees
    models = common.find("TreeNodesModel")
    move_to = models.find("Action[@ID='MoveTo']")
    assert move_to is not None and move_to.find("input_port[@name='pose']") is not None
    assert models.find("Condition[@ID='IsHolding']") is not None
    assert models.find("Action[@ID='Sequence']") is None  # BT.CPP built-ins are not redeclared
    assert models.find("Action[@ID='SceneSetup']") is None  # nor node types the file does not use
    pick = models.find("SubTree[@ID='PICK']")
    ports = {p.attrib["name"]: p.attrib.get("default") for p in pick.findall("inout_port")}
    assert ports["object"] is None and ports["method"] == "dmp"  # no default: a mandatory port
    poses = {k: v for m in models.iter("Metadata") for k, v in m.attrib.items()}["poses"]
    assert decode(poses)["home"] == {"position": [0.369, 0.0, 0.197], "rpy_deg": [180, 0, 0]}
    # the built-ins under BT.CPP's names and ports
    pick_tree = common.find("BehaviorTree[@ID='PICK']")
    assert pick_tree.find("TryCatch/RetryUntilSuccessful").attrib == {"num_attempts": "3"}
    assert [c.tag for c in pick_tree.find("TryCatch")] == ["RetryUntilSuccessful", "SubTree"]  # try, then catch
    switch = common.find("BehaviorTree[@ID='LOOK']/Switch6")
    assert {k: switch.get(k) for k in ("variable", "case_1", "case_6")} == {
        "variable": "{view}", "case_1": "cubes", "case_6": "table"}
    assert [c.tag for c in switch] == ["MoveTo"] * 6 + ["AlwaysFailure"]  # BT.CPP's default child: none here
    look = models.find("SubTree[@ID='LOOK']/inout_port[@name='view']")
    assert look.get("choices") == "cubes;drinks;drinks_side;aside;glass;table"


def test_btcpp_node_set_loads_and_runs_with_bt_cpp_semantics():
    tree = load_tree(XML / "btcpp_nodes.xml")
    result = Runner(tree, rate=50, time_limit=10).run()
    assert result.status == Status.SUCCESS
    board = tree.blackboard
    assert board.get("/greeting") == "hello"
    assert board.get("/fallback_reached") is True  # the Fallback went past two failing children
    assert board.get("/copied") == "hello"  # value="{greeting}" remapped in, target="{copied}" out
    assert board.get("/answer") == 42  # a literal port value, typed like BT.CPP does
    assert board.get("/switched") == "the hello case"  # Switch3 took case_2
    assert board.get("/caught") is True  # TryCatch: the second try child failed, the catch ran
    assert board.get("/target") == "auto"  # _autoremap: the subtree's ports are the parent's same names
    assert board.get("/out") == 7  # {=} remaps to the same name; the model's default fills the other port
    assert board.get("/delayed") is True  # Delay ran its child
    assert board.get("/last") == 3 and board.get("/last_word") == "b"  # LoopInt and LoopString, every item
    # Sleep msec 20 + 40 + 100, Delay 30 (to the next 20 ms tick), a tick per Loop item (as in BT.CPP); no 10 s wait
    assert result.time == pytest.approx(0.28, abs=0.04)


def test_a_file_as_groot2_saves_it_loads_with_its_include():
    tree = load_tree(XML / "groot2_saved.xml")
    assert Runner(tree, rate=50, time_limit=5).run().status == Status.SUCCESS
    board = tree.blackboard
    assert board.get("/count") == [1, 2, 3]  # json: values
    assert board.get("/who") == "robot"  # the main tree's model default: the initial blackboard
    assert board.get("/said") == "hello robot"  # set by the included file's subtree, through {=}
    assert [d.name for d in read_tree(XML / "groot2_saved.xml").subtrees.values()] == ["Greet"]


@pytest.mark.parametrize("name", ["btcpp_nodes.xml", "groot2_saved.xml"])
def test_btcpp_xml_round_trips_through_yaml(name, tmp_path):
    original = read_tree(XML / name)
    yaml_path = converted(XML / name, "yaml", tmp_path / "yaml")
    again = read_tree(converted(yaml_path, "xml", tmp_path / "xml"))
    assert file_data(again) == file_data(original)
    assert canonical(again) == canonical(original)


NONE = "has no bt-runtime equivalent"
REFUSED = {
    "script": f'4:7: <Script>: code="answer := 6 * 7" {NONE}; only assignments of literals are read '
              "(`key := 3; text := 'hi'`); nearest: SetBlackboard (key, value)",
    "script_condition": f'3:5: <ScriptCondition>: code="answer > 41" {NONE}; only a test of one entry against a '
                        "literal is read (`key == 3`, `key != 'hi'`); nearest: CheckBlackboard",
    "precondition_else": f'3:5: <Precondition>: else="SUCCESS" {NONE}; only if="key == literal" (or !=) with '
                         'else="FAILURE" and one child is read; nearest: a Sequence of CheckBlackboard',
    **{f"condition{a}": f"4:7: <AlwaysSuccess>: pre- and post-conditions ({a}) are scripts, which bt-runtime does "
                        "not run; nearest: a Sequence of CheckBlackboard (key, equals or exists) and the node"
       for a in ("_skipIf", "_successIf", "_failureIf", "_while", "_onSuccess", "_onFailure", "_post", "_onHalted")},
    **{f"builtin_{t}": f"3:5: <{t}>: {t} {NONE}: {bmap.UNSUPPORTED[t]}"
       for t in ("IfThenElse", "WhileDoElse", "SequenceWithMemory", "ParallelAll", "KeepRunningUntilFailure")},
    "parallel_two": f'3:5: <Parallel>: success_count="2" failure_count="1" {NONE}; nearest: Parallel success all',
    "switch_without_cases": "3:5: <Switch2>: missing attribute variable; missing attribute case_1",
    "trycatch_on_halt": "3:5: <TryCatch>: only the form with at least 2 children (the try children, then the catch) "
                        'and catch_on_halt="false"',
    "runonce_skip": f'3:5: <RunOnce>: then_skip="true" {NONE}; nearest: OneShot (then_skip="false")',
    "sleep_from_blackboard": "3:5: <Sleep>: 'msec' must be a number of milliseconds",
    "delay_from_blackboard": "3:5: <Delay>: 'delay_msec' must be a number of milliseconds (found '{wait}')",
    "loop_bad_item": "3:5: <LoopInt>: queue item '2.5' is not of type integer",
    "loop_if_empty": f'3:5: <LoopDouble>: if_empty="FAILURE" {NONE}; nearest: ForEach, which succeeds on an empty',
    "retry_forever": f'3:5: <RetryUntilSuccessful>: num_attempts="-1" (forever) {NONE}; nearest: Retry with a number',
    "script_ampersand": "3:35: XML syntax error: not well-formed (invalid token) (in XML an & is written &amp;",
    "model_without_id": "6:5: <SubTree> model: missing attribute ID",
    "btcpp3": '1:1: <root>: BTCPP_format="3": only BT.CPP 4 files (BTCPP_format="4") are read',
    "autoremap_undeclared": "3:5: <SubTree ID=\"Inner\">: _autoremap would share the entries secret",
    "mandatory_port": "3:5: SubTree 'Inner': missing required port 'text'",
    "unknown_node": "4:7: unknown node type 'GripperOpn' (did you mean 'GripperOpen'?)",
    "unknown_port": "3:5: <RetryUntilSuccessful>: port 'max_delay' of BT.CPP's RetryUntilSuccessful",
    "bad_number": "3:5: Repeat: 'times' must be an integer, not a string ('twice')",
    "syntax": "4:5: XML syntax error: mismatched tag",
    "no_main": "1:1: <root>: several <BehaviorTree> and no main_tree_to_execute attribute to say which to run "
               "(one of A, B)",
}


def test_every_refusal_file_is_listed():
    assert {p.stem for p in (XML / "refused").glob("*.xml")} == set(REFUSED)


@pytest.mark.parametrize("name", sorted(REFUSED))
def test_what_cannot_be_expressed_is_refused_naming_the_element(name):
    path = XML / "refused" / f"{name}.xml"
    with pytest.raises(TreeError) as err:
        read_tree(path)
    assert len(err.value.problems) == 1, err.value.problems  # one refusal, no knock-on messages
    assert err.value.problems[0].startswith(f"{path}:{REFUSED[name]}")


def test_cli_convert_and_refusal_exit_codes(tmp_path, capsys):
    out = tmp_path / "demo.xml"
    assert main(["convert", str(ROOT / "trees" / "examples" / "core_demo.yaml"), "--to", "xml",
                 "--out", str(out)]) == 0
    assert main(["validate", str(out)]) == 0
    assert main(["convert", str(XML / "refused" / "script.xml"), "--to", "yaml"]) == 2
    err = capsys.readouterr().err
    assert '<Script>: code="answer := 6 * 7" has no bt-runtime equivalent' in err and "Traceback" not in err


def test_a_timeout_from_the_blackboard_cannot_be_written(tmp_path):
    tree = tmp_path / "t.yaml"
    tree.write_text("version: 1\nroot: {Timeout: {seconds: '{limit}', child: Success}}\n")
    assert main(["convert", str(tree), "--to", "xml"]) == 2


def test_node_models_cover_the_registry(capsys):
    assert main(["nodes", "--format", "btcpp"]) == 0
    models = ET.fromstring(capsys.readouterr().out).find("TreeNodesModel")
    declared = {m.attrib["ID"] for m in models}
    assert {"MoveTo", "Skill", "AskHuman", "CheckBlackboard", "Wait"} <= declared
    assert not declared & {"Sequence", "Fallback", "Timeout", "SubTree"}
    assert all(REGISTRY.get(t) is not None for t in declared)


def test_a_switch_of_one_case_cannot_be_written(tmp_path):
    tree = tmp_path / "t.yaml"
    tree.write_text("version: 1\nroot: {Switch: {variable: '{v}', cases: {a: Success}}}\n")
    with pytest.raises(UserError, match=r"t.yaml:2:8: a Switch of 1 cases \(BT.CPP's Switch2..Switch6 take 2 to 6\)"):
        convert(read_tree(tree), "xml")


@pytest.mark.parametrize("tag", sorted(bmap.UNSUPPORTED))
def test_every_unsupported_builtin_is_refused_naming_the_nearest_equivalent(tag, tmp_path):
    path = tmp_path / "t.xml"
    path.write_text(f'<root BTCPP_format="4">\n  <BehaviorTree ID="Main">\n    <{tag}><AlwaysSuccess/></{tag}>\n'
                    '  </BehaviorTree>\n</root>\n')
    with pytest.raises(TreeError) as err:
        read_tree(path)
    assert err.value.problems == [f"{path}:3:5: <{tag}>: {tag} has no bt-runtime equivalent: {bmap.UNSUPPORTED[tag]}"]
    assert "nearest: " in bmap.UNSUPPORTED[tag]


def test_delay_is_a_wait_before_the_child(tmp_path):
    path = tmp_path / "t.xml"
    path.write_text('<root BTCPP_format="4"><BehaviorTree ID="Main">'
                    '<Delay name="pause" delay_msec="1500"><AlwaysFailure/></Delay></BehaviorTree></root>')
    root = read_tree(path).root
    assert (root.type, root.params["name"], root.params.get("memory", True)) == ("Sequence", "pause", True)
    assert [(c.type, c.params) for c in root.children] == [("Wait", {"seconds": 1.5}), ("Failure", {})]
    result = Runner(load_tree(UPSTREAM / "delay.xml"), rate=50, time_limit=5).run()  # delay_msec="100"
    assert result.status == Status.SUCCESS and result.time == pytest.approx(0.1, abs=0.03)


def test_the_docs_table_is_the_mapping():
    """docs/interop.md holds btcpp_map.library_table() as it is, and it covers BT.CPP's whole node list."""
    assert bmap.library_table() in (ROOT / "docs" / "interop.md").read_text()
    handled = set(bmap.UNSUPPORTED) | set(bmap.COMPOSED) | set(bmap.SWITCH_TAGS) | {"SubTree", bmap.TRY_CATCH} | {
        b.tag for b in bmap.BUILTINS}
    assert set(bmap.LIBRARY) <= handled and len(bmap.LIBRARY) == 42  # src/bt_factory.cpp registers 42 (and SequenceStar
    # only under USE_BTCPP3_OLD_NAMES)


# The C++ nodes BT.CPP's own tests register, as stand-ins that succeed (with the ports the snippets pass)
STAND_INS = {"TestA": (), "TestB": (), "TestC": (), "TestD": (), "TestE": (), "TestF": (), "CountTicks": (),
             "RecordStringValue": ("value",), "RecordDoubleValue": ("value",), "RecordBoolValue": ("value",)}


@pytest.fixture(scope="module")
def upstream_registry():
    REGISTRY.load_entry_points()
    registry = Registry()
    for spec in REGISTRY.specs():
        registry.add(spec)
    for name, ports in STAND_INS.items():
        register_node(name, kind="action", params=[Param(p) for p in ports], registry=registry)(
            REGISTRY.get("Success").factory)
    return registry


def _foreach(doc):
    return doc.root.type, doc.root.params["items"], doc.root.params["as"]


# BT.CPP's own XML (btcpp_upstream/README.md says where each is from): what reading it gives
UPSTREAM_LOADS = {
    "delay.xml": lambda d: [c.type for c in d.root.children] == ["Wait", "Success"],
    "force_failure.xml": lambda d: d.root.type == "ForceFailure",
    "reactive_fallback.xml": lambda d: d.root.type == "ReactiveFallback",
    "async_sequence.xml": lambda d: [(c.type, c.params.get("memory", True)) for c in d.root.children] == [
        ("Sequence", True), ("Sequence", True)],
    "try_catch.xml": lambda d: d.root.type == "TryCatch" and len(d.root.branches["try"]) == 1,
    "subtree_twice.xml": lambda d: [c.name for c in d.root.children] == ["my_task", "my_task"],
    "set_blackboard.xml": lambda d: d.root.params == {"key": "other_point", "value": "{first_point}"},
    "loop_string.xml": lambda d: _foreach(d) == ("ForEach", ["hello", "world", "test"], "val"),
    "loop_double.xml": lambda d: _foreach(d) == ("ForEach", [1.5, 2.5, 3.5], "val"),
    "loop_bool.xml": lambda d: _foreach(d) == ("ForEach", [True, False, True], "val"),
    "loop_int_empty.xml": lambda d: _foreach(d) == ("ForEach", [], "val"),
    "trees/parent_include_child_include_child.xml": lambda d: {"ChildIncludeChild", "ChildChildNoInclude"} <= set(
        d.subtrees),
    "trees/parent_include_child_include_sibling.xml": lambda d: "ChildNoInclude" in d.subtrees,
    "trees/parent_include_child_include_parent.xml": lambda d: "ChildIncludeParent" in d.subtrees,
}
UPSTREAM_REFUSED = {
    "run_once.xml": ['4:13: <RunOnce>: then_skip="true" has no bt-runtime equivalent; nearest: OneShot'],
    "keep_running_until_failure.xml": ["3:11: <KeepRunningUntilFailure>: KeepRunningUntilFailure has no "
                                       "bt-runtime equivalent: nearest: Repeat (times)"],
    "if_then_else.xml": ["3:11: <IfThenElse>: IfThenElse has no bt-runtime equivalent: nearest: Switch"],
    "while_do_else.xml": ["3:11: <WhileDoElse>: WhileDoElse has no bt-runtime equivalent: nearest: a "
                          "ReactiveSequence"],
    "parallel_all.xml": ["3:5: <ParallelAll>: ParallelAll has no bt-runtime equivalent: nearest: Parallel (success: "
                         "all)"],  # its children are not read (so their C++ node types are not reported)
    "sequence_with_memory.xml": ["4:9: <SequenceWithMemory>: SequenceWithMemory has no bt-runtime equivalent: "
                                 "nearest: Sequence (memory: true"],
    "entry_updated.xml": ["6:11: <WasEntryUpdated>: WasEntryUpdated has no bt-runtime equivalent: nearest: "
                          "CheckBlackboard", "10:9: <SkipUnlessUpdated>: SkipUnlessUpdated has no bt-runtime "
                          "equivalent: nearest: CheckBlackboard"],
    # its Script A:=0, B:=0 and Precondition if=" A==0 " are read; KeepRunning is a C++ node of its own
    "precondition.xml": ["7:21: <KeepRunning>: pre- and post-conditions (_while) are scripts, which bt-runtime does "
                         "not run; nearest: a Sequence of CheckBlackboard", "7:21: unknown node type 'KeepRunning'"],
    "scripting.xml": ["6:37: XML syntax error: not well-formed (invalid token) (in XML an & is written &amp;"],
    "switch3.xml": ["4:90: XML syntax error: not well-formed"],  # upstream's own typo: case_2="42 case_3=...
    "first_tree.xml": ["5:13: unknown node type 'CheckBattery'",
                       "6:13: unknown node type 'OpenGripper' (did you mean 'GripperOpen'?)",
                       "7:13: unknown node type 'ApproachObject'", "8:13: unknown node type 'CloseGripper'"],
    "sleep_autoremap.xml": ["8:23: unknown node type 'UpdatePosition'"],
    "subtree_port_remapping.xml": ["1:1: <root>: several <BehaviorTree> and no main_tree_to_execute attribute to "
                                   "say which to run (one of MainTree, MoveRobot)"],
    "test_files/log_test.xml": ["2:1: <root>: several <BehaviorTree> and no main_tree_to_execute"],
    "test_files/subtrees/Talk.xml": ["4:9: <SequenceWithMemory>: SequenceWithMemory has no bt-runtime equivalent"],
    "test_files/Check.xml": ["4:9: <SequenceWithMemory>: SequenceWithMemory has no bt-runtime equivalent"],
    "trees/child/child_include_parent.xml": ["1:1: included file 'DIR/../parent_no_include.xml' is outside the "
                                             "tree's folder DIR; name its folder with --include-dir",
                                             "6:7: unknown subtree 'ParentNoInclude'"],
}


def test_every_upstream_file_is_listed():
    files = {str(p.relative_to(UPSTREAM)) for p in UPSTREAM.rglob("*.xml")}
    included_only = {"trees/parent_no_include.xml", "trees/parent_include_child.xml", "test_files/subtree_test.xml",
                     "trees/child/child_no_include.xml", "trees/child/child_include_child.xml",
                     "trees/child/child_include_sibling.xml", "trees/child/child/child_child_no_include.xml"}
    assert files == set(UPSTREAM_LOADS) | set(UPSTREAM_REFUSED) | included_only


@pytest.mark.parametrize("name", sorted(UPSTREAM_LOADS))
def test_bt_cpp_examples_and_tests_import(name, upstream_registry):
    doc = read_tree(UPSTREAM / name, upstream_registry)
    assert UPSTREAM_LOADS[name](doc)


@pytest.mark.parametrize("name", sorted(UPSTREAM_REFUSED))
def test_bt_cpp_examples_and_tests_are_refused_naming_element_line_and_nearest(name, upstream_registry):
    path = UPSTREAM / name
    with pytest.raises(TreeError) as err:
        read_tree(path, upstream_registry)
    expected = [f"{path}:{e}".replace("DIR", str(path.parent)) for e in UPSTREAM_REFUSED[name]]
    assert len(err.value.problems) == len(expected), err.value.problems
    for problem, start in zip(err.value.problems, expected, strict=True):
        assert problem.startswith(start), (problem, start)


def test_scripts_of_literals_are_blackboard_nodes(tmp_path):
    path = tmp_path / "t.xml"
    path.write_text("""<root BTCPP_format="4"><BehaviorTree ID="Main"><Sequence>
      <Script code=" msg:='hello; world'; n = -3 ;ok:=true " />
      <Script name="one" code="x := 2.5"/>
      <ScriptCondition code="n == -3"/>
      <ScriptCondition name="not" code="msg != 'bye'"/>
      <Precondition if="ok == true" else="FAILURE"><SetBlackboard output_key="ran" value="yes"/></Precondition>
    </Sequence></BehaviorTree></root>""")
    root = read_tree(path).root
    sets, one, check, differs, pre = root.children
    assert [(c.type, c.params) for c in sets.children] == [
        ("SetBlackboard", {"key": "msg", "value": "hello; world"}), ("SetBlackboard", {"key": "n", "value": -3}),
        ("SetBlackboard", {"key": "ok", "value": True})]
    assert (one.type, one.params) == ("SetBlackboard", {"name": "one", "key": "x", "value": 2.5})
    assert (check.type, check.params) == ("CheckBlackboard", {"key": "n", "equals": -3})
    assert (differs.type, differs.params["name"], differs.children[0].params) == (
        "Inverter", "not", {"key": "msg", "equals": "bye"})
    assert [c.type for c in pre.children] == ["CheckBlackboard", "SetBlackboard"]
    tree = load_tree(path)
    assert Runner(tree, rate=50, time_limit=5).run().status == Status.SUCCESS
    assert tree.blackboard.get("/ran") == "yes" and tree.blackboard.get("/msg") == "hello; world"


def test_an_included_file_of_subtrees_only_stays_one(tmp_path, capsys):
    (tmp_path / "lib.yaml").write_text("version: 1\nsubtrees:\n  HELLO:\n    root: {Log: {message: hi}}\n")
    (tmp_path / "main.yaml").write_text("version: 1\ninclude: [lib.yaml]\nroot: {SubTree: {ref: HELLO}}\n")
    xml_path = converted(tmp_path / "main.yaml", "xml", tmp_path / "xml")
    lib = ET.parse(tmp_path / "xml" / "lib.xml").getroot()
    assert lib.attrib == {"BTCPP_format": "4"} and [t.get("ID") for t in lib.findall("BehaviorTree")] == ["HELLO"]
    converted(xml_path, "yaml", tmp_path / "back")
    assert yaml.safe_load((tmp_path / "back" / "lib.yaml").read_text()) == yaml.safe_load(
        (tmp_path / "lib.yaml").read_text())
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "main.yaml").write_text("version: 1\ninclude: [../lib.yaml]\nroot: {SubTree: {ref: HELLO}}\n")
    out = tmp_path / "sub" / "out" / "main.xml"
    assert main(["convert", str(tmp_path / "sub" / "main.yaml"), "--to", "xml", "--include-dir", str(tmp_path),
                 "--out", str(out), "--with-includes"]) == 2
    assert f"include '../lib.yaml' lies outside the folder of {out}" in capsys.readouterr().err
