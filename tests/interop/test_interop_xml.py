"""BT.CPP 4 XML both ways: every tree in trees/ survives YAML -> XML -> YAML, BT.CPP's node set and XML
features load with their semantics, and what cannot be expressed is refused naming the element."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from py_trees.common import Status

from bt_runtime import Runner, load_tree
from bt_runtime.cli import main
from bt_runtime.convert import convert
from bt_runtime.errors import TreeError, UserError
from bt_runtime.recorder import describe
from bt_runtime.registry import CHILD_TYPES, REGISTRY
from bt_runtime.treefile import read_tree

ROOT = Path(__file__).resolve().parents[2]
TREES = sorted((ROOT / "trees").rglob("*.yaml"))
XML = Path(__file__).parent / "xml"


def canonical(doc):
    """What a tree means: node types (a memoryless Sequence is a ReactiveSequence), names, parameters with
    their defaults filled in, a Switch's case labels, subtrees with their ports, the named poses as
    written; descriptions without the folding whitespace."""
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
                         for name, d in doc.subtrees.items()}}


def built(doc_path):
    nodes, table = describe(load_tree(doc_path).root)
    return [(type(n).__name__, row["name"], row["parent"]) for n, row in zip(nodes, table, strict=True)]


@pytest.mark.parametrize("path", TREES, ids=lambda p: p.name)
def test_every_tree_survives_yaml_xml_yaml(path, tmp_path):
    original = read_tree(path)
    xml_path = tmp_path / f"{path.stem}.xml"
    xml_path.write_text(convert(original, "xml"))
    from_xml = read_tree(xml_path)
    yaml_path = tmp_path / f"{path.stem}.yaml"
    yaml_path.write_text(convert(from_xml, "yaml"))
    again = read_tree(yaml_path)
    assert canonical(from_xml) == canonical(original)
    assert canonical(again) == canonical(original)
    assert built(xml_path) == built(path) == built(yaml_path)  # the loaded py_trees structure


def test_xml_of_a_tree_is_bt_cpp_4_with_node_models(tmp_path):
    text = convert(read_tree(ROOT / "trees" / "pour_drink.yaml"), "xml")
    root = ET.fromstring(text)
    assert root.attrib == {"BTCPP_format": "4", "main_tree_to_execute": "pour_drink"}
    trees = {bt.attrib["ID"] for bt in root.findall("BehaviorTree")}
    assert {"pour_drink", "PICK", "POUR_DRINK", "HOME"} <= trees
    models = root.find("TreeNodesModel")
    move_to = models.find("Action[@ID='MoveTo']")
    assert move_to is not None and move_to.find("input_port[@name='pose']") is not None
    assert models.find("Condition[@ID='IsHolding']") is not None
    assert models.find("Action[@ID='Sequence']") is None  # BT.CPP built-ins are not redeclared
    pick = models.find("SubTree[@ID='PICK']")
    ports = {p.attrib["name"]: p.attrib.get("default") for p in pick.findall("inout_port")}
    assert ports["object"] is None and ports["method"] == "dmp"  # no default: a mandatory port
    main_ports = {p.attrib["name"]: p.attrib["default"] for p in models.findall("SubTree[@ID='pour_drink']/inout_port")}
    assert main_ports["tilt"] == "80"  # the initial blackboard
    # the built-ins under BT.CPP's names and ports
    pick_tree = root.find("BehaviorTree[@ID='PICK']")
    assert pick_tree.find("TryCatch/RetryUntilSuccessful").attrib == {"num_attempts": "3"}
    assert [c.tag for c in pick_tree.find("TryCatch")] == ["RetryUntilSuccessful", "SubTree"]  # try, then catch
    switch = root.find("BehaviorTree[@ID='LOOK']/Switch6")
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
    assert result.time == pytest.approx(0.16, abs=0.04)  # Sleep msec: 20 + 40 + 100 ms, and nothing waits 10 s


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
    yaml_path = tmp_path / "nodes.yaml"
    yaml_path.write_text(convert(original, "yaml"))
    xml_path = tmp_path / "nodes.xml"
    xml_path.write_text(convert(read_tree(yaml_path), "xml"))
    assert canonical(read_tree(xml_path)) == canonical(original)


REFUSED = {
    "script": "4:7: <Script>: BT.CPP scripts are not supported",
    "script_condition": "3:5: <ScriptCondition>: BT.CPP scripts are not supported",
    **{f"condition{a}": f"4:7: <AlwaysSuccess>: pre- and post-conditions ({a}) are scripts"
       for a in ("_skipIf", "_successIf", "_failureIf", "_while", "_onSuccess", "_onFailure", "_post", "_onHalted")},
    **{f"builtin_{t}": f"3:5: <{t}>: {t} is a BT.CPP built-in without a bt-runtime equivalent"
       for t in ("IfThenElse", "WhileDoElse", "SequenceWithMemory", "ParallelAll",
                 "KeepRunningUntilFailure", "Delay", "Precondition", "LoopDouble")},
    "parallel_two": "3:5: <Parallel>: only these forms have a bt-runtime equivalent",
    "switch_without_cases": "3:5: <Switch2>: missing attribute variable; missing attribute case_1",
    "trycatch_on_halt": "3:5: <TryCatch>: only the form with at least 2 children (the try children, then the catch) "
                        'and catch_on_halt="false"',
    "runonce_skip": '3:5: <RunOnce>: only these forms have a bt-runtime equivalent: then_skip="false"',
    "sleep_from_blackboard": "3:5: <Sleep>: 'msec' must be a number of milliseconds",
    "btcpp3": '1:1: <root>: BTCPP_format="4" required (found none',
    "autoremap_undeclared": "3:5: <SubTree ID=\"Inner\">: _autoremap would share the entries secret",
    "mandatory_port": "3:5: SubTree 'Inner': missing required port 'text'",
    "unknown_node": "4:7: unknown node type 'GripperOpn' (did you mean 'GripperOpen'?)",
    "unknown_port": "3:5: <RetryUntilSuccessful>: port 'max_delay' of BT.CPP's RetryUntilSuccessful",
    "bad_number": "3:5: Repeat: 'times' must be an integer, not a string ('twice')",
    "syntax": "4:5: XML syntax error: mismatched tag",
    "no_main": "1:1: <root>: several <BehaviorTree> and no main_tree_to_execute attribute",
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
    assert "<Script>: BT.CPP scripts are not supported" in err and "Traceback" not in err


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
