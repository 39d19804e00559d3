"""Import guard: the reference utils.py imports metaworld at the top; these measurements run
DMC tasks only, so no Meta-World environment is provided."""
