<root BTCPP_format="4" >
       <BehaviorTree>
          <Delay delay_msec="100">
            <AlwaysSuccess/>
          </Delay>
       </BehaviorTree>
    </root>
