<root BTCPP_format="4">
  <BehaviorTree ID="Main">
    <Parallel success_count="2"><AlwaysSuccess/><AlwaysSuccess/><AlwaysSuccess/></Parallel>
  </BehaviorTree>
</root>
