<root BTCPP_format="4">
  <BehaviorTree ID="Main">
    <AlwaysSuccess/>
  </BehaviorTree>
  <TreeNodesModel>
    <SubTree><input_port name="some_port"/></SubTree>
  </TreeNodesModel>
</root>
