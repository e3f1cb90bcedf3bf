<root BTCPP_format="4">
  <BehaviorTree ID="Main">
    <Delay>
      <AlwaysSuccess/>
    </Delay>
  </BehaviorTree>
</root>
