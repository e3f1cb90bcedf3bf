<root BTCPP_format="4">
  <BehaviorTree ID="Main">
    <SequenceWithMemory>
      <AlwaysSuccess/>
    </SequenceWithMemory>
  </BehaviorTree>
</root>
