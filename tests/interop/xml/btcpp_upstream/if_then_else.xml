<root BTCPP_format="4">
       <BehaviorTree>
          <IfThenElse>
            <AlwaysSuccess/>  <!-- condition -->
            <AlwaysFailure/>  <!-- then -->
            <TestA/>          <!-- else -->
          </IfThenElse>
       </BehaviorTree>
    </root>
