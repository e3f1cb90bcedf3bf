<root BTCPP_format="4">
  <BehaviorTree ID="Main">
    <Switch2>
      <AlwaysSuccess/>
    </Switch2>
  </BehaviorTree>
</root>
