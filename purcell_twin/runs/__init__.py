"""Running a command as a pure function of its parameters: the registries of plants and commands, each run."""
