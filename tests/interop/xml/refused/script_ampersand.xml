<root BTCPP_format="4">
  <BehaviorTree ID="Main">
    <ScriptCondition code="A > 1 && B < 2"/>
  </BehaviorTree>
</root>
