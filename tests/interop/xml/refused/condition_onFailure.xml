<root BTCPP_format="4">
  <BehaviorTree ID="Main">
    <Sequence>
      <AlwaysSuccess _onFailure="answer == 42"/>
    </Sequence>
  </BehaviorTree>
</root>
