<root BTCPP_format="4">
  <BehaviorTree ID="Main">
    <RetryUntilSuccessful num_attempts="2" max_delay="3"><AlwaysSuccess/></RetryUntilSuccessful>
  </BehaviorTree>
</root>
