<root BTCPP_format="4">
  <BehaviorTree ID="Main">
    <LoopDouble>
      <AlwaysSuccess/>
    </LoopDouble>
  </BehaviorTree>
</root>
