<root BTCPP_format="4">
  <BehaviorTree ID="Main">
    <ParallelAll>
      <AlwaysSuccess/>
    </ParallelAll>
  </BehaviorTree>
</root>
