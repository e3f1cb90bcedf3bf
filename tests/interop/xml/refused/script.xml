<root BTCPP_format="4">
  <BehaviorTree ID="Main">
    <Sequence>
      <Script code="answer := 42"/>
    </Sequence>
  </BehaviorTree>
</root>
