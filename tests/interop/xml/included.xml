<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4">
  <BehaviorTree ID="Greet">
    <Sequence>
      <Log message="hello {who}"/>
      <SetBlackboard output_key="/said" value="hello robot"/>
    </Sequence>
  </BehaviorTree>
  <TreeNodesModel>
    <SubTree ID="Greet"><input_port name="who"/></SubTree>
  </TreeNodesModel>
</root>
