"""The unit models both plants use: the ASM1 kinetics and their temperature laws, the Takacs settler,
streams and their mixing, the primary clarifier, the separators, ADM1 and its interfaces. A unit imports
no plant assembly (``plant.bsm1``, ``plant.bsm2``)."""
