<root BTCPP_format="4">
  <BehaviorTree ID="Main">
    <Sequence>
      <AlwaysSuccess _onSuccess="answer == 42"/>
    </Sequence>
  </BehaviorTree>
</root>
