"""Flight logs in: one reader protocol, a registry of formats, profiles to channels."""
