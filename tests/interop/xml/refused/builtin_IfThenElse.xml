<root BTCPP_format="4">
  <BehaviorTree ID="Main">
    <IfThenElse>
      <AlwaysSuccess/>
    </IfThenElse>
  </BehaviorTree>
</root>
