<root BTCPP_format="4">
  <BehaviorTree ID="Main">
    <Sequence>
      <AlwaysSuccess _post="answer == 42"/>
    </Sequence>
  </BehaviorTree>
</root>
