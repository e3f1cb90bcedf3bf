<root BTCPP_format="4">
  <BehaviorTree ID="Main">
    <Repeat num_cycles="twice"><AlwaysSuccess/></Repeat>
  </BehaviorTree>
</root>
