"""The modified relay feedback test: the law, its limit cycles in simulation and their DF."""
