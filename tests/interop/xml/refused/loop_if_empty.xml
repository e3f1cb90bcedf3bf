<root BTCPP_format="4">
  <BehaviorTree ID="Main">
    <LoopDouble queue="" if_empty="FAILURE" value="{x}">
      <AlwaysSuccess/>
    </LoopDouble>
  </BehaviorTree>
</root>
