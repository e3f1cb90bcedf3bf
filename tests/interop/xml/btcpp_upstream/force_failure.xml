<root BTCPP_format="4">
       <BehaviorTree>
          <ForceFailure>
            <AlwaysSuccess/>
          </ForceFailure>
       </BehaviorTree>
    </root>
