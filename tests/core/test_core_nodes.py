"""Semantics of the core node types built from YAML."""

import core_test_nodes
from helpers import build, events, run, tick
from py_trees.common import Status


def test_sequence_with_memory_resumes_at_running_child(tmp_path):
    tree = build(tmp_path, """
        root:
          Sequence:
            children:
              - Scripted: {name: a}
              - Scripted: {name: b, script: [RUNNING, RUNNING, SUCCESS]}
    """)
    assert tick(tree, 3) == Status.SUCCESS
    assert len(events("tick", "a")) == 1
    assert len(events("tick", "b")) == 3


def test_reactive_sequence_rechecks_earlier_children(tmp_path):
    tree = build(tmp_path, """
        root:
          ReactiveSequence:
            children:
              - Scripted: {name: a}
              - Scripted: {name: b, script: [RUNNING, RUNNING, SUCCESS]}
    """)
    assert tick(tree, 3) == Status.SUCCESS
    assert len(events("tick", "a")) == 3


def test_reactive_sequence_halts_running_child_before_anything_else_starts(tmp_path):
    tree = build(tmp_path, """
        blackboard: {ok: true}
        root:
          Fallback:
            children:
              - ReactiveSequence:
                  children:
                    - CheckBlackboard: {key: ok, equals: true}
                    - Scripted: {name: action, script: [RUNNING]}
              - Scripted: {name: safe}
    """)
    assert tick(tree) == Status.RUNNING
    tree.blackboard.set("/ok", False)
    assert tick(tree) == Status.SUCCESS
    log = core_test_nodes.EVENTS
    halt = log.index(("terminate", "action", "INVALID"))
    assert halt < log.index(("init", "safe"))


def test_fallback_first_child_that_does_not_fail_wins(tmp_path):
    tree = build(tmp_path, """
        root:
          Selector:
            children:
              - Scripted: {name: a, script: [FAILURE]}
              - Scripted: {name: b, script: [SUCCESS]}
              - Scripted: {name: c}
    """)
    assert tick(tree) == Status.SUCCESS
    assert events("tick", "c") == []


def test_parallel_all_waits_for_every_child_and_one_for_the_first(tmp_path):
    body = """
        root:
          Parallel:
            success: {policy}
            children:
              - Wait: {{seconds: 0.1}}
              - Wait: {{seconds: 0.3}}
    """
    result = run(build(tmp_path, body.format(policy="all")))
    assert result.status == Status.SUCCESS and abs(result.time - 0.3) < 0.03
    result = run(build(tmp_path, body.format(policy="one")))
    assert result.status == Status.SUCCESS and abs(result.time - 0.1) < 0.03


def test_parallel_fails_when_a_child_fails(tmp_path):
    tree = build(tmp_path, """
        root:
          Parallel:
            children:
              - Scripted: {name: slow, script: [RUNNING]}
              - Scripted: {name: bad, script: [RUNNING, FAILURE]}
    """)
    assert tick(tree, 2) == Status.FAILURE
    assert ("terminate", "slow", "INVALID") in core_test_nodes.EVENTS


def test_retry_counts_attempts_in_total(tmp_path):
    body = """
        root:
          Retry:
            attempts: {n}
            child: {{Scripted: {{name: flaky, script: [FAILURE]}}}}
    """
    assert run(build(tmp_path, body.format(n=3))).status == Status.FAILURE
    assert len(events("init", "flaky")) == 3
    assert run(build(tmp_path, body.format(n=1))).status == Status.FAILURE
    assert len(events("init", "flaky")) == 1


def test_retry_stops_at_first_success(tmp_path):
    tree = build(tmp_path, """
        blackboard: {ok: false}
        root:
          Retry:
            attempts: 5
            child:
              Fallback:
                children:
                  - CheckBlackboard: {key: ok, equals: true}
                  - Sequence:
                      children:
                        - SetBlackboard: {key: ok, value: true}
                        - Failure
    """)
    assert run(tree).status == Status.SUCCESS


def test_repeat_runs_a_succeeding_child_times_times(tmp_path):
    tree = build(tmp_path, """
        root:
          Repeat:
            times: 3
            child: {Scripted: {name: s, script: [RUNNING, SUCCESS]}}
    """)
    assert run(tree).status == Status.SUCCESS
    assert len(events("init", "s")) == 3


def test_timeout_uses_runner_time_and_halts_the_child(tmp_path):
    tree = build(tmp_path, """
        root:
          Timeout:
            seconds: 0.5
            child: {Scripted: {name: slow, script: [RUNNING]}}
    """)
    result = run(tree)
    assert result.status == Status.FAILURE
    assert 0.5 <= result.time < 0.55
    assert ("terminate", "slow", "INVALID") in core_test_nodes.EVENTS
    assert "timed out" in tree.root.feedback_message


def test_timeout_passes_a_child_that_finishes_in_time(tmp_path):
    tree = build(tmp_path, """
        root:
          Timeout: {seconds: 1.0, child: {Wait: {seconds: 0.5}}}
    """)
    assert run(tree).status == Status.SUCCESS


def test_one_shot_does_not_tick_again(tmp_path):
    tree = build(tmp_path, """
        root:
          Sequence:
            memory: false
            children:
              - OneShot: {child: {Scripted: {name: once}}}
              - Scripted: {name: after, script: [RUNNING]}
    """)
    tick(tree, 4)
    assert len(events("tick", "once")) == 1
    assert len(events("tick", "after")) == 4


def test_inverter_and_forced_results(tmp_path):
    for node, child, expected in [("Inverter", "Success", Status.FAILURE), ("Inverter", "Failure", Status.SUCCESS),
                                  ("ForceSuccess", "Failure", Status.SUCCESS),
                                  ("ForceFailure", "Success", Status.FAILURE)]:
        tree = build(tmp_path, f"root: {{{node}: {{child: {child}}}}}\n")
        assert tick(tree) == expected, (node, child)


def test_for_each_sets_the_item_and_fails_at_first_failure(tmp_path):
    tree = build(tmp_path, """
        blackboard: {things: [a, b, c]}
        root:
          ForEach:
            items: "{things}"
            as: thing
            child:
              Sequence:
                children:
                  - SetBlackboard: {key: /literal, value: "{{thing}}"}
                  - Inverter: {child: {CheckBlackboard: {key: thing, equals: b}}}
    """)
    assert run(tree).status == Status.FAILURE
    assert tree.blackboard.get("/thing") == "b"
    assert tree.blackboard.get("/literal") == "{thing}"  # "{{...}}" is literal text, not a reference


def test_for_each_runs_child_once_per_item(tmp_path):
    tree = build(tmp_path, """
        root:
          ForEach:
            items: [1, 2, 3]
            as: n
            child: {Scripted: {name: body, script: [RUNNING, SUCCESS]}}
    """)
    assert run(tree).status == Status.SUCCESS
    assert len(events("init", "body")) == 3


def test_for_each_over_an_empty_list_succeeds_without_ticking(tmp_path):
    tree = build(tmp_path, """
        root:
          ForEach: {items: [], as: x, child: {Scripted: {name: body}}}
    """)
    assert tick(tree) == Status.SUCCESS
    assert events("tick", "body") == []


def test_wait_runs_for_runner_time(tmp_path):
    result = run(build(tmp_path, "root: {Wait: {seconds: 1.0}}\n"), rate=10)
    assert result.status == Status.SUCCESS
    assert abs(result.time - 1.0) < 1e-9
    assert result.ticks == 11


def test_missing_blackboard_entry_fails_the_node_naming_it(tmp_path):
    tree = build(tmp_path, "root: {Wait: {seconds: \"{delay}\"}}\n")
    assert tick(tree) == Status.FAILURE
    assert "/delay" in tree.root.feedback_message


def test_reference_with_attribute_path_and_overrides(tmp_path):
    tree = build(tmp_path, """
        blackboard: {cfg: {delay: 5.0}}
        root: {Timeout: {seconds: "{cfg.delay}", child: Running}}
    """, blackboard={"cfg": {"delay": 0.2}})
    result = run(tree)
    assert result.status == Status.FAILURE and abs(result.time - 0.2) < 0.03


SUBTREES = """
        subtrees:
          remember:
            ports:
              value: {required: true}
              out: {default: null}
              label: {default: plain}
            root:
              Sequence:
                children:
                  - SetBlackboard: {key: local, value: "{value}"}
                  - SetBlackboard: {key: out, value: "{label}"}
                  - SetBlackboard: {key: /last, value: "{value}"}
"""


def test_subtree_keys_are_local_to_each_instance(tmp_path):
    tree = build(tmp_path, """
        blackboard: {a: 1, b: 2}
        root:
          Sequence:
            children:
              - SubTree: {ref: remember, value: "{a}"}
              - SubTree: {ref: remember, value: "{b}", label: fancy}
    """ + SUBTREES)
    assert run(tree).status == Status.SUCCESS
    entries = dict(tree.blackboard.items())
    assert entries["/remember#1/local"] == 1 and entries["/remember#2/local"] == 2
    assert entries["/remember#1/out"] == "plain" and entries["/remember#2/out"] == "fancy"
    assert entries["/last"] == 2 and "/local" not in entries


def test_subtree_port_bound_to_an_entry_writes_through(tmp_path):
    tree = build(tmp_path, """
        blackboard: {a: 1}
        root: {SubTree: {ref: remember, value: "{a}", out: "{result}"}}
    """ + SUBTREES)
    assert run(tree).status == Status.SUCCESS
    assert tree.blackboard.get("/result") == "plain"


def test_nested_subtrees_scope_under_their_parent(tmp_path):
    tree = build(tmp_path, """
        root: {SubTree: {ref: outer}}
        subtrees:
          outer:
            root:
              Sequence:
                children:
                  - SetBlackboard: {key: x, value: outer}
                  - SubTree: {ref: inner, y: "{x}"}
          inner:
            ports: {y: {required: true}}
            root: {SetBlackboard: {key: got, value: "{y}"}}
    """)
    assert run(tree).status == Status.SUCCESS
    assert tree.blackboard.get("/outer#1/inner#2/got") == "outer"


def test_include_makes_subtrees_usable(tmp_path):
    (tmp_path / "lib.yaml").write_text("version: 1\nsubtrees:\n  hello:\n    root: {SetBlackboard: {key: /hi, value: 1}}\n")
    tree = build(tmp_path, "include: [lib.yaml]\nroot: {SubTree: {ref: hello}}\n")
    assert run(tree).status == Status.SUCCESS and tree.blackboard.get("/hi") == 1


def test_log_replaces_entries_inside_its_message(tmp_path):
    tree = build(tmp_path, """
        blackboard: {obj: {name: cube, n: 2}}
        root: {Log: {message: "picked {obj.name} x{obj.n} {{literal}}"}}
    """)
    assert tick(tree) == Status.SUCCESS
    assert tree.root.feedback_message == "picked cube x2 {literal}"
    tree = build(tmp_path, "root: {Log: {message: 'a {missing} b'}}\n")
    assert tick(tree) == Status.FAILURE and "/missing" in tree.root.feedback_message


def test_the_run_freezes_what_existed_before_it_out_of_garbage_collection_and_hands_it_back(tmp_path):
    import gc

    from bt_runtime.run.runner import Runner

    class FreezeSeen:
        counts: list[int] = []

        def start(self, tree, context): ...
        def tick(self, tree, tick_count, now): self.counts.append(gc.get_freeze_count())
        def stop(self, tree, status): ...

    tree = build(tmp_path, "root: {Wait: {seconds: 0.1}}")
    before = gc.get_freeze_count()
    Runner(tree, rate=50, time_limit=5, observers=[FreezeSeen()]).run()
    assert min(FreezeSeen.counts) > before   # a full collection during a tick skips the tree, the models...
    assert gc.get_freeze_count() == 0        # ...and after the run they are collectable again
