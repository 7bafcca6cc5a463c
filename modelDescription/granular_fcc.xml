<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="granular_fcc" instantiationToken="{60773ace-b1ba-350a-a421-858a19b18d80}" description="demfem adaptive DEM/FEM blast solver, scene &quot;granular_fcc&quot; (3D, 1 bodies, 0 load zones, 0 monitors): pressures in, damage and fragment metrics out" author="the demfem developers" version="0.1.0" license="MIT" generationTool="demfem 0.1.0" generationDateAndTime="2026-12-21T19:20:10Z" variableNamingConvention="structured">
  <CoSimulation modelIdentifier="demfem" needsExecutionTool="false" canBeInstantiatedOnlyOncePerProcess="false" canGetAndSetFMUState="true" canSerializeFMUState="true" providesDirectionalDerivatives="false" providesAdjointDerivatives="false" providesPerElementDependencies="false" canHandleVariableCommunicationStepSize="true" maxOutputDerivativeOrder="0" providesIntermediateUpdate="true" mightReturnEarlyFromDoStep="true" canReturnEarlyAfterIntermediateUpdate="true" hasEventMode="false" providesEvaluateDiscreteStates="false"/>
  <UnitDefinitions>
    <Unit name="1">
      <BaseUnit/>
    </Unit>
    <Unit name="J">
      <BaseUnit kg="1" m="2" s="-2"/>
    </Unit>
    <Unit name="kg">
      <BaseUnit kg="1"/>
    </Unit>
    <Unit name="m/s">
      <BaseUnit m="1" s="-1"/>
    </Unit>
    <Unit name="s">
      <BaseUnit s="1"/>
      <DisplayUnit name="ms" factor="1000"/>
    </Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <Float64Type name="Time" quantity="Time" unit="s" displayUnit="ms"/>
    <Float64Type name="Velocity" quantity="Velocity" unit="m/s"/>
    <Float64Type name="Mass" quantity="Mass" unit="kg"/>
    <Float64Type name="Energy" quantity="Energy" unit="J"/>
    <Float64Type name="Fraction" quantity="Fraction" unit="1"/>
    <Float64Type name="Ratio" quantity="Ratio" unit="1"/>
  </TypeDefinitions>
  <LogCategories>
    <Category name="logEvents" description="Debug: initialization, scene loading, communication steps, early returns, FMU states"/>
    <Category name="logStatusWarning" description="Why a call returned fmi3Warning (always logged)"/>
    <Category name="logStatusDiscard" description="Why a call returned fmi3Discard, e.g. a stability guard that tripped (always logged)"/>
    <Category name="logStatusError" description="Why a call returned fmi3Error: bad scene, parameter or input, illegal call (always logged)"/>
    <Category name="logStatusFatal" description="Why a call returned fmi3Fatal (always logged)"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="0.001" stepSize="0.001"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" description="Simulation time" causality="independent" variability="continuous" declaredType="Time"/>
    <Float64 name="solver.dtSafety" valueReference="1" description="Fraction of the stable step the solver takes, in (0, 1]" causality="parameter" variability="fixed" declaredType="Ratio" start="0.9" initial="exact" min="0.001" max="1"/>
    <Float64 name="solver.switchRatio" valueReference="2" description="Conversion trigger of adaptive bodies: fraction of the strength of solver.trigger&apos;s criterion, in (0, 1]" causality="parameter" variability="fixed" declaredType="Ratio" start="0.9" initial="exact" min="0.001" max="1"/>
    <UInt64 name="fragments.minParticles" valueReference="3" description="Smallest detached piece counted as a fragment, in particles" causality="parameter" variability="fixed" start="2" initial="exact"/>
    <UInt64 name="solver.trigger" valueReference="4" description="Conversion criterion of adaptive bodies: 0 = tresca (Tresca stress against trescaStrength), 1 = rankine (largest principal stress against tensileStrength), 2 = mohr_coulomb (needs the scene&apos;s friction_angle)" causality="parameter" variability="fixed" start="0" initial="exact" min="0" max="2"/>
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
  </ModelStructure>
</fmiModelDescription>
