<root BTCPP_format="4">
  <BehaviorTree ID="Main">
    <Precondition>
      <AlwaysSuccess/>
    </Precondition>
  </BehaviorTree>
</root>
