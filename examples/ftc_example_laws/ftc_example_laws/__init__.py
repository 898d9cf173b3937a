"""Example laws for ftc_controller, in a package of their own (docs/extending.md)."""
