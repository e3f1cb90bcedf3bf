<?xml version="1.0" encoding="UTF-8"?>
<!-- BT.CPP 4's node set as far as bt-runtime has equivalents (Delay and Loop* as compositions), subtree remapping, {=} and _autoremap -->
<root BTCPP_format="4" main_tree_to_execute="Main">
  <BehaviorTree ID="Main">
    <Sequence name="all">
      <SetBlackboard output_key="greeting" value="hello"/>
      <ReactiveSequence>
        <AlwaysSuccess/>
        <Sleep msec="20"/>
      </ReactiveSequence>
      <ReactiveFallback>
        <AlwaysFailure/>
        <ForceSuccess><AlwaysFailure/></ForceSuccess>
      </ReactiveFallback>
      <Fallback name="first that does not fail">
        <Inverter><AlwaysSuccess/></Inverter>
        <ForceFailure><AlwaysSuccess/></ForceFailure>
        <SetBlackboard output_key="fallback_reached" value="true"/>
      </Fallback>
      <Parallel success_count="-1" failure_count="1">
        <Sleep msec="40"/>
        <AlwaysSuccess/>
      </Parallel>
      <Parallel success_count="1">
        <Sleep msec="10000"/>
        <AlwaysSuccess/>
      </Parallel>
      <Timeout msec="500"><Sleep msec="100"/></Timeout>
      <RetryUntilSuccessful num_attempts="3"><AlwaysSuccess/></RetryUntilSuccessful>
      <Repeat num_cycles="2"><Action ID="Log" message="hello is {greeting}"/></Repeat>
      <RunOnce then_skip="false"><AlwaysSuccess/></RunOnce>
      <Switch3 variable="{greeting}" case_1="hi" case_2="hello" case_3="bye">
        <AlwaysFailure/>
        <SetBlackboard output_key="switched" value="the hello case"/>
        <AlwaysFailure/>
        <AlwaysFailure/>
      </Switch3>
      <ForceSuccess>
        <TryCatch name="try, fail, catch">
          <AlwaysSuccess/>
          <AlwaysFailure/>
          <SetBlackboard output_key="caught" value="true"/>
        </TryCatch>
      </ForceSuccess>
      <SubTree ID="Store" name="copy" value="{greeting}" target="{copied}"/>
      <SubTree ID="Store" name="literal" value="42" target="{answer}"/>
      <SubTree ID="Store" name="same names" _autoremap="true"/>
      <SubTree ID="Defaults" out="{=}"/>
      <Delay delay_msec="30"><SetBlackboard output_key="delayed" value="true"/></Delay>
      <AsyncSequence><AlwaysSuccess/><AlwaysSuccess/></AsyncSequence>
      <AsyncFallback><AlwaysFailure/><AlwaysSuccess/></AsyncFallback>
      <LoopInt queue="1;2;3" value="{i}"><SetBlackboard output_key="last" value="{i}"/></LoopInt>
      <LoopString queue="{words}" value="{word}"><SetBlackboard output_key="last_word" value="{word}"/></LoopString>
      <Condition ID="CheckBlackboard" key="copied" equals="hello"/>
    </Sequence>
  </BehaviorTree>

  <BehaviorTree ID="Store">
    <SetBlackboard output_key="target" value="{value}"/>
  </BehaviorTree>

  <BehaviorTree ID="Defaults">
    <SetBlackboard output_key="out" value="{in}"/>
  </BehaviorTree>

  <TreeNodesModel>
    <SubTree ID="Main">
      <inout_port name="value" default="auto"/>
      <inout_port name="target" default="none"/>
      <inout_port name="words" default="json:[&quot;a&quot;, &quot;b&quot;]"/>
    </SubTree>
    <SubTree ID="Store">
      <input_port name="value"/>
      <output_port name="target"/>
    </SubTree>
    <SubTree ID="Defaults">
      <input_port name="in" default="7"/>
      <output_port name="out"/>
    </SubTree>
    <Action ID="Log"><input_port name="message"/></Action>
  </TreeNodesModel>
</root>
