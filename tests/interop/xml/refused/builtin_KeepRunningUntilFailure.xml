<root BTCPP_format="4">
  <BehaviorTree ID="Main">
    <KeepRunningUntilFailure>
      <AlwaysSuccess/>
    </KeepRunningUntilFailure>
  </BehaviorTree>
</root>
