<root BTCPP_format="4">
  <BehaviorTree ID="Main">
    <Precondition if="A == 0" else="SUCCESS">
      <AlwaysSuccess/>
    </Precondition>
  </BehaviorTree>
</root>
