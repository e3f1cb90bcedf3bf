<root BTCPP_format="4">
  <BehaviorTree ID="Main">
    <RunOnce><AlwaysSuccess/></RunOnce>
  </BehaviorTree>
</root>
