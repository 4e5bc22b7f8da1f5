<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="TypesC" guid="{6f1a3c2e-vbi-types-c-0001}"
  description="An input, an output and a parameter of every FMI 2.0 type (Real, Integer, Boolean, String, Enumeration)"
  generationTool="hand-written C (tests/exchange/c_fmus)" variableNamingConvention="structured"
  numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="TypesC" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="false"/>
  <TypeDefinitions>
    <SimpleType name="Level">
      <Enumeration>
        <Item name="low" value="1" description="Low"/>
        <Item name="high" value="2" description="High"/>
      </Enumeration>
    </SimpleType>
  </TypeDefinitions>
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="offset" valueReference="0" causality="parameter" variability="fixed" description="Added to n"><Integer start="0"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="invert" valueReference="0" causality="parameter" variability="fixed" description="Inverts b"><Boolean start="false"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="prefix" valueReference="0" causality="parameter" variability="fixed" description="Put before s"><String start=""/></ScalarVariable>
    <!-- 4 --><ScalarVariable name="level" valueReference="4" causality="parameter" variability="fixed" description="A level"><Enumeration declaredType="Level" start="1"/></ScalarVariable>
    <!-- 5 --><ScalarVariable name="r_in" valueReference="0" causality="input" variability="continuous" description="Real input"><Real start="0.0"/></ScalarVariable>
    <!-- 6 --><ScalarVariable name="n_in" valueReference="1" causality="input" variability="discrete" description="Integer input"><Integer start="0"/></ScalarVariable>
    <!-- 7 --><ScalarVariable name="b_in" valueReference="1" causality="input" variability="discrete" description="Boolean input"><Boolean start="false"/></ScalarVariable>
    <!-- 8 --><ScalarVariable name="s_in" valueReference="1" causality="input" variability="discrete" description="String input"><String start=""/></ScalarVariable>
    <!-- 9 --><ScalarVariable name="r" valueReference="1" causality="output" variability="continuous" initial="calculated" description="r_in + k"><Real/></ScalarVariable>
    <!-- 10 --><ScalarVariable name="n" valueReference="2" causality="output" variability="discrete" initial="calculated" description="n_in + offset + k"><Integer/></ScalarVariable>
    <!-- 11 --><ScalarVariable name="b" valueReference="2" causality="output" variability="discrete" initial="calculated" description="b_in XOR invert XOR (k odd)"><Boolean/></ScalarVariable>
    <!-- 12 --><ScalarVariable name="s" valueReference="2" causality="output" variability="discrete" initial="calculated" description="prefix, k, and s_in in brackets"><String/></ScalarVariable>
    <!-- 13 --><ScalarVariable name="k" valueReference="3" causality="output" variability="discrete" initial="calculated" description="Steps taken"><Integer/></ScalarVariable>
    <!-- 14 --><ScalarVariable name="level_out" valueReference="5" causality="output" variability="discrete" initial="calculated" description="The level"><Enumeration declaredType="Level"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="9" dependencies=""/>
      <Unknown index="10" dependencies=""/>
      <Unknown index="11" dependencies=""/>
      <Unknown index="12" dependencies=""/>
      <Unknown index="13" dependencies=""/>
      <Unknown index="14" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="9"/>
      <Unknown index="10"/>
      <Unknown index="11"/>
      <Unknown index="12"/>
      <Unknown index="13"/>
      <Unknown index="14"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
