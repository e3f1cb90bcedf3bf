<root BTCPP_format="4">
  <BehaviorTree ID="Main">
    <TryCatch catch_on_halt="true">
      <AlwaysFailure/>
      <AlwaysSuccess/>
    </TryCatch>
  </BehaviorTree>
</root>
