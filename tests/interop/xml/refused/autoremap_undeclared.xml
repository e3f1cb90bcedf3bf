<root BTCPP_format="4" main_tree_to_execute="Main">
  <BehaviorTree ID="Main">
    <SubTree ID="Inner" _autoremap="true"/>
  </BehaviorTree>
  <BehaviorTree ID="Inner">
    <SetBlackboard output_key="result" value="{secret}"/>
  </BehaviorTree>
</root>
