"""Running a plant under a controller: the controller contract, the solver settings both plants take,
the one simulation loop and its result."""
