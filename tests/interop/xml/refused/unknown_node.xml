<root BTCPP_format="4">
  <BehaviorTree ID="Main">
    <Sequence>
      <GripperOpn/>
    </Sequence>
  </BehaviorTree>
</root>
