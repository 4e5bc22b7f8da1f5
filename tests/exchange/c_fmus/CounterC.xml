<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="CounterC" guid="{6f1a3c2e-vbi-counter-c-0001}"
  description="Counts its steps; at its limit it ends the simulation, discards the step, or fails, by on_limit"
  generationTool="hand-written C (tests/exchange/c_fmus)" variableNamingConvention="structured"
  numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="CounterC" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="false"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="limit" valueReference="0" causality="parameter" variability="fixed" description="Steps counted before the FMU stops"><Integer start="5"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="on_limit" valueReference="1" causality="parameter" variability="fixed" description="Status of the step past the limit: 0 discard and terminate, 1 discard, 2 error, 3 fatal, 4 warning, 5 pending"><Integer start="0"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="fraction" valueReference="0" causality="parameter" variability="fixed" description="Part of the refused step done before terminating (on_limit 0)"><Real start="0.0"/></ScalarVariable>
    <!-- 4 --><ScalarVariable name="u" valueReference="2" causality="input" variability="continuous" description="An input, not used"><Real start="0.0"/></ScalarVariable>
    <!-- 5 --><ScalarVariable name="count" valueReference="2" causality="output" variability="discrete" initial="exact" description="Steps taken"><Integer start="0"/></ScalarVariable>
    <!-- 6 --><ScalarVariable name="time" valueReference="1" causality="output" variability="continuous" initial="exact" description="Time reached"><Real unit="s" start="0.0"/></ScalarVariable>
    <!-- 7 --><ScalarVariable name="done" valueReference="0" causality="output" variability="discrete" initial="exact" description="count has reached limit"><Boolean start="false"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="5" dependencies=""/>
      <Unknown index="6" dependencies=""/>
      <Unknown index="7" dependencies=""/>
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
