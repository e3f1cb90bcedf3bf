<root BTCPP_format="4">
       <BehaviorTree>
          <KeepRunningUntilFailure>
            <SuccessThenFail/>
          </KeepRunningUntilFailure>
       </BehaviorTree>
    </root>
