<root BTCPP_format="4">
  <BehaviorTree ID="Main">
    <Sequence>
      <Script code="answer := 6 * 7"/>
    </Sequence>
  </BehaviorTree>
</root>
