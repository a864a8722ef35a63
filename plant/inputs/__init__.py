"""What the plant is fed: the influent files and their reader, the weather, the scenarios of the
studies, the built-in influent generator."""
