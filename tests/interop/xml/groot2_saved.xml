<?xml version="1.0" encoding="UTF-8"?>
<!-- as Groot2 saves a project file: an include, explicit Action/Control/Decorator/Condition tags,
     the monitor's _uid and _fullpath attributes (ignored) and node models of its own (ours come from the registry) -->
<root BTCPP_format="4" main_tree_to_execute="Saved">
  <include path="included.xml"/>
  <BehaviorTree ID="Saved" _fullpath="">
    <Control ID="Sequence" name="main" _uid="1">
      <Action ID="SetBlackboard" output_key="count" value="json:[1, 2, 3]" _uid="2"/>
      <Decorator ID="Inverter" _uid="3">
        <Condition ID="CheckBlackboard" key="missing" exists="true" _uid="4"/>
      </Decorator>
      <SubTree ID="Greet" who="{=}" _fullpath="Greet::5" _uid="5"/>
      <CheckBlackboard key="said" equals="hello robot"/>
    </Control>
  </BehaviorTree>
  <TreeNodesModel>
    <Action ID="SetBlackboard" editable="true"><input_port name="output_key"/></Action>
    <SubTree ID="Saved"><inout_port name="who" default="robot"/></SubTree>
  </TreeNodesModel>
</root>
