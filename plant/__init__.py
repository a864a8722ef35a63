"""The plants: the IWA Benchmark Simulation Models No. 1 and No. 2 in CasADi, with their sensors,
actuators, local loops, inputs and economics. The package imports nothing above it.

Its rooms:

- ``plant.units``: the unit models both plants use (the ASM1 kinetics and their temperature laws, the
  Takacs settler, streams and their mixing, the primary clarifier, the thickener and dewatering,
  ADM1 and its interfaces). A unit imports no plant assembly.
- ``plant.bsm1``: the BSM1 assembly (the five reactors and the settler, its state layout, the
  integrated system with its loops and sensors, its simulator, steady state and evaluation).
- ``plant.bsm2``: the BSM2 assembly (its parameters and state layout, the plant-wide DAE, its steady
  state, integration, evaluation and influent).
- ``plant.inputs``: what the plant is fed (influent files, the weather, scenarios, the built-in
  influent generator).
- ``plant.economics``: what running it costs (the operation cost, the electricity tariffs).
- ``plant.instrumentation``: what a controller sees and moves (sensors and noise, the local PI loops,
  the operation a controller returns, its handles).
- ``plant.simulation``: the controller contract, the solver settings both plants take, the one
  simulation loop and its result.
- ``plant.infrastructure``: what is not plant (the shipped files' checks, atomic file writes, the C
  compilation of CasADi functions, the store-key rules, the sources a run's code is made of).
- ``plant.errors``: the failures of an integration.
"""
