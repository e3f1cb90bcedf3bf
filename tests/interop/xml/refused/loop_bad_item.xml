<root BTCPP_format="4">
  <BehaviorTree ID="Main">
    <LoopInt queue="1;2.5;3" value="{i}">
      <AlwaysSuccess/>
    </LoopInt>
  </BehaviorTree>
</root>
