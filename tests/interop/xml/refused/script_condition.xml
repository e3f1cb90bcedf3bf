<root BTCPP_format="4">
  <BehaviorTree ID="Main">
    <ScriptCondition code="answer > 41"/>
  </BehaviorTree>
</root>
