"""Plumbing shared by the FTC nodes; no math lives here."""
