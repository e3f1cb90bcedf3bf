<root BTCPP_format="4">
  <BehaviorTree ID="Main">
    <Delay delay_msec="{wait}">
      <AlwaysSuccess/>
    </Delay>
  </BehaviorTree>
</root>
