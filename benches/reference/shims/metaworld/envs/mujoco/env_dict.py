"""Empty task tables: asking the reference code for a Meta-World task fails with a KeyError."""
ALL_V1_ENVIRONMENTS: dict = {}
ALL_V2_ENVIRONMENTS: dict = {}
