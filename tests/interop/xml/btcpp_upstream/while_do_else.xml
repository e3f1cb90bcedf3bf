<root BTCPP_format="4">
       <BehaviorTree>
          <WhileDoElse>
            <AlwaysSuccess/>  <!-- condition -->
            <AlwaysFailure/>  <!-- do -->
            <TestA/>          <!-- else -->
          </WhileDoElse>
       </BehaviorTree>
    </root>
