<root BTCPP_format="4">
  <BehaviorTree ID="Main">
    <WhileDoElse>
      <AlwaysSuccess/>
    </WhileDoElse>
  </BehaviorTree>
</root>
