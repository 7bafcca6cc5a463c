<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="tunnel" instantiationToken="{3df0a97e-b566-8159-88fc-4ca8fd075725}" description="demfem adaptive DEM/FEM blast solver, scene &quot;tunnel&quot; (2D, 2 bodies, 1 load zones, 2 monitors): pressures in, damage and fragment metrics out" author="the demfem developers" version="0.1.0" license="MIT" generationTool="demfem 0.1.0" generationDateAndTime="2026-12-21T21:48:36Z" variableNamingConvention="structured">
  <CoSimulation modelIdentifier="demfem" needsExecutionTool="false" canBeInstantiatedOnlyOncePerProcess="false" canGetAndSetFMUState="true" canSerializeFMUState="true" providesDirectionalDerivatives="false" providesAdjointDerivatives="false" providesPerElementDependencies="false" canHandleVariableCommunicationStepSize="true" maxOutputDerivativeOrder="0" providesIntermediateUpdate="true" mightReturnEarlyFromDoStep="true" canReturnEarlyAfterIntermediateUpdate="true" hasEventMode="false" providesEvaluateDiscreteStates="false"/>
  <UnitDefinitions>
    <Unit name="1">
      <BaseUnit/>
    </Unit>
    <Unit name="J">
      <BaseUnit kg="1" m="2" s="-2"/>
    </Unit>
    <Unit name="Pa">
      <BaseUnit kg="1" m="-1" s="-2"/>
      <DisplayUnit name="MPa" factor="0.000001"/>
    </Unit>
    <Unit name="kg">
      <BaseUnit kg="1"/>
    </Unit>
    <Unit name="m">
      <BaseUnit m="1"/>
      <DisplayUnit name="mm" factor="1000"/>
    </Unit>
    <Unit name="m/s">
      <BaseUnit m="1" s="-1"/>
    </Unit>
    <Unit name="m3">
      <BaseUnit m="3"/>
    </Unit>
    <Unit name="s">
      <BaseUnit s="1"/>
      <DisplayUnit name="ms" factor="1000"/>
    </Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <Float64Type name="Time" quantity="Time" unit="s" displayUnit="ms"/>
    <Float64Type name="Pressure" quantity="Pressure" unit="Pa" displayUnit="MPa"/>
    <Float64Type name="Stress" quantity="Stress" unit="Pa" displayUnit="MPa"/>
    <Float64Type name="Length" quantity="Length" unit="m" displayUnit="mm"/>
    <Float64Type name="Velocity" quantity="Velocity" unit="m/s"/>
    <Float64Type name="Mass" quantity="Mass" unit="kg"/>
    <Float64Type name="Energy" quantity="Energy" unit="J"/>
    <Float64Type name="Fraction" quantity="Fraction" unit="1"/>
    <Float64Type name="Ratio" quantity="Ratio" unit="1"/>
    <Float64Type name="Volume" quantity="Volume" unit="m3"/>
  </TypeDefinitions>
  <LogCategories>
    <Category name="logEvents" description="Debug: initialization, scene loading, communication steps, early returns, FMU states"/>
    <Category name="logStatusWarning" description="Why a call returned fmi3Warning (always logged)"/>
    <Category name="logStatusDiscard" description="Why a call returned fmi3Discard, e.g. a stability guard that tripped (always logged)"/>
    <Category name="logStatusError" description="Why a call returned fmi3Error: bad scene, parameter or input, illegal call (always logged)"/>
    <Category name="logStatusFatal" description="Why a call returned fmi3Fatal (always logged)"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="0.004" stepSize="0.00002"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" description="Simulation time" causality="independent" variability="continuous" declaredType="Time"/>
    <Float64 name="solver.dtSafety" valueReference="1" description="Fraction of the stable step the solver takes, in (0, 1]" causality="parameter" variability="fixed" declaredType="Ratio" start="0.9" initial="exact" min="0.001" max="1"/>
    <Float64 name="solver.switchRatio" valueReference="2" description="Conversion trigger of adaptive bodies: fraction of the strength of solver.trigger&apos;s criterion, in (0, 1]" causality="parameter" variability="fixed" declaredType="Ratio" start="0.9" initial="exact" min="0.001" max="1"/>
    <UInt64 name="fragments.minParticles" valueReference="3" description="Smallest detached piece counted as a fragment, in particles" causality="parameter" variability="fixed" start="2" initial="exact"/>
    <UInt64 name="solver.trigger" valueReference="4" description="Conversion criterion of adaptive bodies: 0 = tresca (Tresca stress against trescaStrength), 1 = rankine (largest principal stress against tensileStrength), 2 = mohr_coulomb (needs the scene&apos;s friction_angle)" causality="parameter" variability="fixed" start="0" initial="exact" min="0" max="2"/>
    <Float64 name="material.concrete.trescaStrength" valueReference="10" description="Tresca strength (conversion trigger and damage.maxTrescaRatio) of material concrete" causality="parameter" variability="fixed" declaredType="Stress" start="30000000" initial="exact" min="0"/>
    <Float64 name="material.concrete.tensileStrength" valueReference="11" description="Tensile strength of the bonds of the particle packing (and of the rankine and mohr_coulomb conversion triggers) of material concrete" causality="parameter" variability="fixed" declaredType="Stress" start="3000000" initial="exact" min="0"/>
    <Float64 name="material.concrete.shearStrength" valueReference="12" description="Shear strength of the bonds of the particle packing of material concrete" causality="parameter" variability="fixed" declaredType="Stress" start="6000000" initial="exact" min="0"/>
    <Float64 name="material.masonry.trescaStrength" valueReference="13" description="Tresca strength (conversion trigger and damage.maxTrescaRatio) of material masonry" causality="parameter" variability="fixed" declaredType="Stress" start="4000000" initial="exact" min="0"/>
    <Float64 name="material.masonry.tensileStrength" valueReference="14" description="Tensile strength of the bonds of the particle packing (and of the rankine and mohr_coulomb conversion triggers) of material masonry" causality="parameter" variability="fixed" declaredType="Stress" start="500000" initial="exact" min="0"/>
    <Float64 name="material.masonry.shearStrength" valueReference="15" description="Shear strength of the bonds of the particle packing of material masonry" causality="parameter" variability="fixed" declaredType="Stress" start="1000000" initial="exact" min="0"/>
    <Float64 name="load.cavity.pressure" valueReference="1000" description="Gauge pressure on the faces of load zone cavity (body box), &gt;= -101325 Pa (suction down to vacuum)" causality="input" variability="continuous" declaredType="Pressure" intermediateUpdate="true" start="0" min="-101325"/>
    <Float64 name="damage.convertedFraction" valueReference="2000" description="Volume fraction of the adaptive structure now modelled by discrete elements" causality="output" variability="continuous" declaredType="Fraction" initial="calculated" min="0" max="1"/>
    <Float64 name="damage.brokenBondFraction" valueReference="2001" description="Fraction of the initial particle bonds that are broken" causality="output" variability="continuous" declaredType="Fraction" initial="calculated" min="0" max="1"/>
    <Float64 name="damage.maxTrescaRatio" valueReference="2002" description="Largest Tresca stress over Tresca strength among the intact elements" causality="output" variability="continuous" declaredType="Ratio" initial="calculated" min="0"/>
    <UInt64 name="fragments.count" valueReference="2003" description="Detached pieces of at least fragments.minParticles particles" causality="output" variability="discrete" initial="calculated"/>
    <Float64 name="fragments.largestMass" valueReference="2004" description="Mass of the largest counted fragment" causality="output" variability="continuous" declaredType="Mass" initial="calculated" min="0"/>
    <Float64 name="fragments.ejectedMass" valueReference="2005" description="Mass of all detached pieces, whatever their size" causality="output" variability="continuous" declaredType="Mass" initial="calculated" min="0"/>
    <Float64 name="fragments.maxSpeed" valueReference="2006" description="Largest centre-of-mass speed of the counted fragments" causality="output" variability="continuous" declaredType="Velocity" initial="calculated" min="0"/>
    <Float64 name="fragments.kineticEnergy" valueReference="2007" description="Kinetic energy of the counted fragments" causality="output" variability="continuous" declaredType="Energy" initial="calculated" min="0"/>
    <Float64 name="energy.kinetic" valueReference="2008" description="Kinetic energy of the whole model" causality="output" variability="continuous" declaredType="Energy" initial="calculated" min="0"/>
    <Float64 name="energy.strain" valueReference="2009" description="Stored elastic energy: elements, bonds and contact springs" causality="output" variability="continuous" declaredType="Energy" initial="calculated" min="0"/>
    <Float64 name="energy.externalWork" valueReference="2010" description="Work done by the loads since the start" causality="output" variability="continuous" declaredType="Energy" initial="calculated"/>
    <Float64 name="energy.dissipated" valueReference="2011" description="Energy dissipated by damping, bulk viscosity, friction, broken bonds and conversions" causality="output" variability="continuous" declaredType="Energy" initial="calculated"/>
    <Float64 name="energy.balanceError" valueReference="2012" description="Relative energy balance error (kinetic + stored + dissipated - input) / input" causality="output" variability="continuous" declaredType="Ratio" initial="calculated"/>
    <UInt64 name="solver.substeps" valueReference="2013" description="Subcycles taken in the last communication step" causality="output" variability="discrete" initial="calculated"/>
    <Float64 name="solver.dt" valueReference="2014" description="Length of the last subcycle" causality="output" variability="continuous" declaredType="Time" initial="calculated" min="0"/>
    <UInt64 name="solver.particles" valueReference="2015" description="Active particles" causality="output" variability="discrete" initial="calculated"/>
    <UInt64 name="solver.elements" valueReference="2016" description="Active finite elements" causality="output" variability="discrete" initial="calculated"/>
    <Float64 name="damage.damagedMass" valueReference="2017" description="Mass of the particles with at least one broken bond (full particle mass in an adaptive body)" causality="output" variability="continuous" declaredType="Mass" initial="calculated" min="0"/>
    <Float64 name="fragments.meanMass" valueReference="2018" description="Mass-weighted mean mass of all detached pieces, sum m^2 / sum m (0 without any)" causality="output" variability="continuous" declaredType="Mass" initial="calculated" min="0"/>
    <Float64 name="monitor.invert.displacement.x" valueReference="2100" description="Displacement along x of monitor point invert at [0.0, -1.5]" causality="output" variability="continuous" declaredType="Length" initial="calculated"/>
    <Float64 name="monitor.invert.displacement.y" valueReference="2101" description="Displacement along y of monitor point invert at [0.0, -1.5]" causality="output" variability="continuous" declaredType="Length" initial="calculated"/>
    <Float64 name="monitor.crown.displacement.x" valueReference="2103" description="Displacement along x of monitor point crown at [0.0, 1.5]" causality="output" variability="continuous" declaredType="Length" initial="calculated"/>
    <Float64 name="monitor.crown.displacement.y" valueReference="2104" description="Displacement along y of monitor point crown at [0.0, 1.5]" causality="output" variability="continuous" declaredType="Length" initial="calculated"/>
    <Float64 name="load.cavity.normalDisplacement" valueReference="3000" description="Mean normal displacement of the faces of load zone cavity, area-weighted, positive along the outward normal (two-way coupling)" causality="output" variability="continuous" declaredType="Length" initial="calculated"/>
    <Float64 name="load.cavity.normalVelocity" valueReference="3001" description="Mean normal velocity of the faces of load zone cavity, area-weighted, positive along the outward normal (two-way coupling)" causality="output" variability="continuous" declaredType="Velocity" initial="calculated"/>
    <Float64 name="load.cavity.damageDepth" valueReference="5000" description="Depth below the faces (along their inward normal, reference configuration) reached by damaged material (converted elements, particles with broken bonds) contiguous from the face of load zone cavity" causality="output" variability="continuous" declaredType="Length" initial="calculated" min="0"/>
    <Float64 name="load.cavity.damagedVolume" valueReference="5001" description="Volume of the converted elements (and broken-bond particles of unmeshed bodies) under the faces of load zone cavity" causality="output" variability="continuous" declaredType="Volume" initial="calculated" min="0"/>
    <Float64 name="load.cavity.breach" valueReference="5002" description="1 when damage reaches the opposite free face through the thickness under some face, else 0 of load zone cavity" causality="output" variability="continuous" declaredType="Fraction" initial="calculated" min="0" max="1"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2000" dependencies=""/>
    <Output valueReference="2001" dependencies=""/>
    <Output valueReference="2002" dependencies=""/>
    <Output valueReference="2003" dependencies=""/>
    <Output valueReference="2004" dependencies=""/>
    <Output valueReference="2005" dependencies=""/>
    <Output valueReference="2006" dependencies=""/>
    <Output valueReference="2007" dependencies=""/>
    <Output valueReference="2008" dependencies=""/>
    <Output valueReference="2009" dependencies=""/>
    <Output valueReference="2010" dependencies=""/>
    <Output valueReference="2011" dependencies=""/>
    <Output valueReference="2012" dependencies=""/>
    <Output valueReference="2013" dependencies=""/>
    <Output valueReference="2014" dependencies=""/>
    <Output valueReference="2015" dependencies=""/>
    <Output valueReference="2016" dependencies=""/>
    <Output valueReference="2017" dependencies=""/>
    <Output valueReference="2018" dependencies=""/>
    <Output valueReference="2100" dependencies=""/>
    <Output valueReference="2101" dependencies=""/>
    <Output valueReference="2103" dependencies=""/>
    <Output valueReference="2104" dependencies=""/>
    <Output valueReference="3000" dependencies=""/>
    <Output valueReference="3001" dependencies=""/>
    <Output valueReference="5000" dependencies=""/>
    <Output valueReference="5001" dependencies=""/>
    <Output valueReference="5002" dependencies=""/>
    <InitialUnknown valueReference="2000"/>
    <InitialUnknown valueReference="2001"/>
    <InitialUnknown valueReference="2002"/>
    <InitialUnknown valueReference="2003"/>
    <InitialUnknown valueReference="2004"/>
    <InitialUnknown valueReference="2005"/>
    <InitialUnknown valueReference="2006"/>
    <InitialUnknown valueReference="2007"/>
    <InitialUnknown valueReference="2008"/>
    <InitialUnknown valueReference="2009"/>
    <InitialUnknown valueReference="2010"/>
    <InitialUnknown valueReference="2011"/>
    <InitialUnknown valueReference="2012"/>
    <InitialUnknown valueReference="2013"/>
    <InitialUnknown valueReference="2014"/>
    <InitialUnknown valueReference="2015"/>
    <InitialUnknown valueReference="2016"/>
    <InitialUnknown valueReference="2017"/>
    <InitialUnknown valueReference="2018"/>
    <InitialUnknown valueReference="2100"/>
    <InitialUnknown valueReference="2101"/>
    <InitialUnknown valueReference="2103"/>
    <InitialUnknown valueReference="2104"/>
    <InitialUnknown valueReference="3000"/>
    <InitialUnknown valueReference="3001"/>
    <InitialUnknown valueReference="5000"/>
    <InitialUnknown valueReference="5001"/>
    <InitialUnknown valueReference="5002"/>
  </ModelStructure>
</fmiModelDescription>
