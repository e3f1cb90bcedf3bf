<root BTCPP_format="4">
  <BehaviorTree ID="Main">
    <Sleep msec="{pause}"/>
  </BehaviorTree>
</root>
