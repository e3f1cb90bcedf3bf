<root BTCPP_format="4">
       <BehaviorTree>
          <LoopInt queue="" if_empty="SUCCESS" value="{val}">
            <CountTicks/>
          </LoopInt>
       </BehaviorTree>
    </root>
