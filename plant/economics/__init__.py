"""What running the plant costs: the operation cost (energy, sludge, effluent fines) and the
electricity tariffs."""
