"""The BSM2 plant-wide model (Jeppsson et al. 2007; Gernaey et al. 2014): its parameters and state
layout, the one CasADi DAE of every unit, its steady state, integration, evaluation and influent."""
