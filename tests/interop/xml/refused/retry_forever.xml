<root BTCPP_format="4">
  <BehaviorTree ID="Main">
    <RetryUntilSuccessful num_attempts="-1">
      <AlwaysSuccess/>
    </RetryUntilSuccessful>
  </BehaviorTree>
</root>
