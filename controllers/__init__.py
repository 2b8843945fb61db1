"""Controllers of the swimmer: gaits, the motor PD loop, identification and path following."""
