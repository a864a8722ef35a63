"""The BSM1 plant (Alex et al. 2008): five ASM1 reactors and a 10-layer settler, its state layout and
parameters, the integrated system with its local loops, sensors and actuators, its simulator, steady
state and evaluation."""
