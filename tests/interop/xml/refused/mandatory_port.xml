<root BTCPP_format="4" main_tree_to_execute="Main">
  <BehaviorTree ID="Main">
    <SubTree ID="Inner"/>
  </BehaviorTree>
  <BehaviorTree ID="Inner">
    <Action ID="Log" message="{text}"/>
  </BehaviorTree>
  <TreeNodesModel>
    <SubTree ID="Inner"><input_port name="text"/></SubTree>
  </TreeNodesModel>
</root>
