"""What is not plant: the shipped files' checks, atomic file writes, the C compilation of CasADi
functions, the store-key rules, the range checks of settings, the sources a run's code is made of."""
